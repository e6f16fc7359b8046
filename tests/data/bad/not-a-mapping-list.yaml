# the document is a list
# expect: expected a mapping of keys .* at the top level, found a list
# line: 4
- system  # <-
- task
