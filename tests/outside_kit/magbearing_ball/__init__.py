"""A magbearing plant kit outside the magbearing package: a steel ball levitated under
one electromagnet (1 DOF), one gap sensor, a PID (``magbearing.controllers.pid``).

Registered as the entry point ``ball`` of the group ``magbearing.plants``, so that a
scenario with ``plant.model = "ball"`` runs through ``magbearing run``.
"""
