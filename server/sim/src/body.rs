//! The agent's body: the vertical cylinder that the navigation grid, the scene format's rules
//! (ceilings and doors above it) and the furniture generator all measure against. A leaf
//! module, so that scenes and the grid share it without depending on each other.

/// Agent (cylinder) radius, metres. Habitat's default is 0.1 m; 0.2 m keeps agents from
/// squeezing between furniture legs that a 2.5-D box model fills in.
pub const AGENT_RADIUS_M: f32 = 0.2;
/// Agent height, metres.
pub const AGENT_HEIGHT_M: f32 = 1.5;
/// Obstacles lower than this are stepped over, metres.
pub const STEP_HEIGHT_M: f32 = 0.1;
