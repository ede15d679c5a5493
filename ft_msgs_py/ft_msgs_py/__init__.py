"""The graph contract: topic names, QoS profiles, labelled Float64MultiArray layouts, stage and event
codes, message <-> numpy conversions, CDR encoding and decoding (``cdr``: the primitives).
"""
