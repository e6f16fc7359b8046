"""One reader per problem-file section: ``read_SECTION(r, path, raw, ...)`` checks the raw
mapping at ``path`` and returns its record (motionuq.spec.schema), recording errors in the
Reader ``r`` (motionuq.spec.readers). ``SECTION_KEYS`` tuples name the keys each accepts."""
