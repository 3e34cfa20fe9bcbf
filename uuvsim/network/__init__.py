"""The fleet's links: LANCOM's acoustic network, its messages, and the surface radio (WAN).

``lan`` carries every agent's broadcasts over an ``acoustic`` channel (ideal, or TDMA slots with
range-dependent loss), ``messages`` defines what is sent and its size, ``wan`` is the radio link
a surfaced vehicle has to the Supervisor.
"""
