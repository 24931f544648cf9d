from famsim.apps.cli import entry

entry()
