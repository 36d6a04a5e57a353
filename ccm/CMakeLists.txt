# ccmkit::ccm: filled in by its issue.
