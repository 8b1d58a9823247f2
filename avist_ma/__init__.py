"""avist_ma: multi-agent CubeSat inspection environments around space-station meshes."""

__version__ = "0.1.0"
