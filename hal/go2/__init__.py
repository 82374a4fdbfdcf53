"""``unilegs.hal.go2`` (source folder ``hal/go2/``): the Go2 backend: unitree_sdk2 wire format, zenoh transport,
the HAL, and a MuJoCo emulator that speaks the same wire format."""
