"""``unilegs.hal.can`` (source folder ``hal/can/``): MIT-mode CAN motors: frame packing, the HAL, and a virtual-bus
motor emulator."""
