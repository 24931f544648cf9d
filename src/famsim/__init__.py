"""famsim: a MuJoCo virtual testbed of a hydraulic linear dynamometer used as a
hardware-in-the-loop load emulator for fluidic artificial muscles (FAMs)."""

__version__ = "0.1.0"
