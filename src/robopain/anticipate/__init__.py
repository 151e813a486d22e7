"""Collision anticipation (thesis chapter 4): seeing pain coming.

The detector labels videos of the robot's body camera (:mod:`.videos`); a stateful
convolutional recurrent :mod:`.anticipator` learns from those labels which frames come
shortly before a hit (:mod:`.training`); ground truth grades it and the one-ball
avoidance task built on it (:mod:`.evaluation`); :mod:`.speed` measures its inference.
"""
