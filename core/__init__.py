"""``unilegs`` (source folder ``core/``): the robot descriptions, the observation/action contract, policy layouts,
the MuJoCo model builder and binding: what training and the runtime share. Imports nothing else of UniLegs."""
