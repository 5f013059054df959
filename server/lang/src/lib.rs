//! crona-lang: being built (see its issue).
