//! crona-client: a remote vectorized env over Zenoh, implementing crona-sim's `VecEnv` trait.
