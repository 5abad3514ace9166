# bad input: a list at the top level
- robot
- start
