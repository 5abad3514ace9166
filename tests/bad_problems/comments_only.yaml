# bad input: comments and nothing else
# a problem file with only comments
