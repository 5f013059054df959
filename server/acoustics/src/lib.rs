//! crona-acoustics: being built (see its issue).
