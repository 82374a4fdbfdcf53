"""``unilegs.training`` (source folder ``training/``): the vectorised MuJoCo env, rewards, terrain, randomisation,
PPO teachers, evaluation, students and distillation. Imports ``unilegs`` only; never ``unilegs.export``."""
