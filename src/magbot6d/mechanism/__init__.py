"""The MagBot as a mechanism, MuJoCo-free: its parts, bodies and joints (what the simulation builds its scene from)
and the load it puts on its movers (the feed-forward's load model)."""
