"""uavbench: energy- and age-aware UAV data-collection benchmark."""

__version__ = "0.1.0"
