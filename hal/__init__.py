"""``unilegs.hal`` (source folder ``hal/``): the hardware interface (``base.py``, its lifecycle) and its backends:
MuJoCo (``sim.py``), Unitree Go2 over zenoh (``go2/``), MIT-mode CAN motors (``can/``). Imports ``unilegs`` only."""
