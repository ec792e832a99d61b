"""CEASE model library: the algorithms of the paper (SCE, OUE law, safe region, CPE, COOS) and their geometry.

Pure numpy in, numpy out: no I/O (but reading the packaged URDF), no threads, no clocks.
"""
