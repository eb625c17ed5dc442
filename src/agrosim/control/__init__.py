"""Control: what each drive is commanded — the IK reference, a compensation, input shaping.

The compensations of the drive command, the input shapers of the reference's time law and where
along a path they are designed. May import :mod:`agrosim.scenario`, :mod:`agrosim.physics`,
:mod:`agrosim.model`, :mod:`agrosim.choices` and :mod:`agrosim.errors`.
"""
