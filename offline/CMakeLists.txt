# ccmkit::offline: filled in by its issue.
