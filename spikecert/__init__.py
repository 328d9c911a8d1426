"""spikecert: certify and simulate feedback loops with spiking sensor links."""

__version__ = "0.1.0"
