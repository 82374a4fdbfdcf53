"""``unilegs.export`` (source folder ``export/``): students and teachers to one self-describing ONNX file, third-party
policies wrapped by layout, parity checks, the ``unilegs-export`` command. Imports ``unilegs.training``."""
