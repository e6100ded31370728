"""The MuJoCo plant of the space free-flyer (mic_sffr/plant/README.md).

Modules: ``kinematics`` (planar forward kinematics, no MuJoCo), ``model`` (MJCF generation, qpos
layout), ``plant`` (the Plant class: step, command, sensors, ground truth), ``native`` (the
mic.forces plugin and the native sampler), ``cli`` (``describe``, ``simulate``), ``bench``
(real-time factor and momentum drift), ``paths`` (the one build-folder rule). Importing the
package imports nothing heavy; import the submodule you need.
"""
