"""Integrations with other libraries' learners (not the core: each may import its library).

``import rdr_advice`` imports none of them; import the one you use, e.g.
``from rdr_advice.integrations.sb3 import AdvisedDQN`` (the ``rdr-advice[sb3]`` extra).
"""
