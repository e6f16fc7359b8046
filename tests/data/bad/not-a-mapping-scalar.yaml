# the document is a string
# expect: at the top level, found 'just some text'
# line: 4
just some text  # <-
