"""Rerun recordings: every run as an ``.rrd`` an engineer can read at a glance.

``recording``: the file, its layout and its close; ``world``: what one world
logs; ``snapshot``: a PNG of a recording through the headless viewer.
"""
