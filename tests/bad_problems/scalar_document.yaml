# bad input: a single string
just some text
