"""Browser viewer (Viser): 3D playback, mode shapes and rope-tension plots."""
