"""``unilegs.runtime`` (source folder ``runtime/``): the real-time control loop, safety filter, ONNX policy, operator
inputs, telemetry and the ``unilegs-run`` command. Imports ``unilegs`` and ``unilegs.hal``."""
