"""Control laws of uuvsim: the ND-MPC of FORMCTRL, and (later) LOWCTRL and its tuning."""
