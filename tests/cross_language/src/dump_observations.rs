//! Writes the bytes of every observation an in-process env produces, for the cross-language
//! determinism test (`test_determinism.py` beside this crate): each Python backend must produce
//! the same bytes for the same options, seed and actions.
//!
//! `dump_observations SCENE NUM_ENVS TEAM SEED STEPS OUT [HORIZON]`: resets with SEED, then steps STEPS
//! times with actions `(step * 7 + env * 3 + agent) % 4`; after the reset and each step it
//! appends, per observation key in spec order, the little-endian bytes of the observations,
//! then of the final observations where done (zeros elsewhere), then reward (f32), terminated
//! and truncated (u8), episode ids (u32 LE).

use std::io::Write;

use crona_python::{Options, Team, env_config};
use crona_sim::env::{Batch, SimVecEnv, VecEnv};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (scene, envs, team, seed, steps, out, horizon) = match args.as_slice() {
        [a, b, c, d, e, f] => (a, b, c, d, e, f, None),
        [a, b, c, d, e, f, h] => (a, b, c, d, e, f, Some(h.parse()?)),
        _ => {
            return Err(
                "usage: dump_observations SCENE NUM_ENVS TEAM SEED STEPS OUT [HORIZON]".into(),
            );
        }
    };
    let mut options = Options::new(scene, envs.parse()?);
    options.team = Team::Text(team.clone());
    options.horizon = horizon;
    let config = env_config(&options).map_err(|e| e.to_string())?;
    let mut env = SimVecEnv::new(&config)?;
    let (n, a) = (env.spec().num_envs, env.spec().num_agents);
    let mut file = std::io::BufWriter::new(std::fs::File::create(out)?);
    let batch = env.reset(Some(seed.parse()?))?;
    write_batch(&mut file, batch)?;
    for step in 0..steps.parse::<usize>()? {
        let actions: Vec<u8> = (0..n * a)
            .map(|k| ((step * 7 + (k / a) * 3 + k % a) % 4) as u8)
            .collect();
        let batch = env.step(&actions)?;
        write_batch(&mut file, batch)?;
    }
    file.flush()?;
    Ok(())
}

fn write_batch(out: &mut impl Write, batch: &Batch) -> std::io::Result<()> {
    let n = batch.reward.len();
    for t in &batch.observations {
        out.write_all(t.as_bytes())?;
    }
    for t in &batch.final_observations {
        let per = t.spec.per_env() * t.spec.dtype.size();
        let bytes = t.as_bytes();
        for i in 0..n {
            if batch.done(i) {
                out.write_all(&bytes[i * per..(i + 1) * per])?;
            } else {
                out.write_all(&vec![0u8; per])?;
            }
        }
    }
    for r in &batch.reward {
        out.write_all(&r.to_le_bytes())?;
    }
    out.write_all(&batch.terminated)?;
    out.write_all(&batch.truncated)?;
    for id in &batch.episode_id {
        out.write_all(&id.to_le_bytes())?;
    }
    Ok(())
}
