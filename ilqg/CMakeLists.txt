# ccmkit::ilqg: filled in by its issue.
