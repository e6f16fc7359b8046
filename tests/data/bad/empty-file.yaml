# only comments
# expect: empty problem file
# line: 1
# nothing here
