"""Layer 6, results on disk and on screen: rerun recordings, the viewer, and files written whole
or not at all. Imports the layers below.
"""
