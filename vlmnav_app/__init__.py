"""VLMnav Console: a VLM drives a simulated robot through apartments with the VLMnav method."""

__version__ = "0.1.0"
