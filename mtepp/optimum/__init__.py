"""The offline optimum of Problem 1 with the wind known: the yardstick (direct multiple shooting
with CasADi, imported lazily; the single robot's minimum time in closed form).
"""
