"""The MuJoCo plant of the space free-flyer (mic_sffr/plant/README.md).

Modules: ``model`` (MJCF generation, qpos layout), ``plant`` (the Plant class: step, command,
sensors, ground truth), ``native`` (the mic.forces plugin and the native sampler), ``cli``
(``describe``, ``simulate``, ``mjcf``, ``dbc``, ``resolve``), ``bench`` (real-time factor and
momentum drift). Importing the package imports nothing heavy; import the submodule you need.
"""
