# ccmkit::rmppi: filled in by its issue.
