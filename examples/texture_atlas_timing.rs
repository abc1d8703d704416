//! Times `texture::build` (atlas side only: charts, packing, samples, fills; the colour is an
//! analytic function, not the engine) on a seeded 200k-face vase at a 16M-texel budget, for
//! BENCHMARKS.md. Run: `cargo run --release --example texture_atlas_timing [faces] [texels]`.

use std::time::Instant;

use photofuse::texture::{self, TextureParams};

fn main() -> photofuse::Result<()> {
    let args: Vec<u64> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let faces_wanted = args.first().copied().unwrap_or(200_000);
    let texels = args.get(1).copied().unwrap_or(16_000_000);
    let rows = ((faces_wanted as f64 / 5.0).sqrt()) as u32;
    let around = (faces_wanted as u32 / (2 * rows)).max(3);
    let r = |z: f64| 0.45 + 0.2 * (2.2 * z).sin() + 0.05 * (9.0 * z).cos();
    let mut positions = Vec::new();
    for j in 0..=rows {
        let z = 1.8 * j as f64 / rows as f64;
        for i in 0..around {
            let a = std::f64::consts::TAU * i as f64 / around as f64;
            positions.push([r(z) * a.cos(), r(z) * a.sin(), z]);
        }
    }
    let id = |i: u32, j: u32| j * around + i % around;
    let mut faces = Vec::new();
    for j in 0..rows {
        for i in 0..around {
            faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    let params = TextureParams { texel_size: Some(1e-5), max_texels: Some(texels), ..TextureParams::default() };
    let mut colour = |p: &[[f64; 3]], _: &[[f32; 3]]| -> photofuse::Result<(Vec<[f32; 3]>, Vec<bool>)> {
        let c = p
            .iter()
            .map(|q| {
                [
                    0.5 + 0.25 * (2.0 * q[0]).sin() as f32,
                    0.5 + 0.25 * (3.0 * q[1]).cos() as f32,
                    0.5 + 0.2 * (40.0 * q[2]).sin() as f32,
                ]
            })
            .collect();
        Ok((c, vec![true; p.len()]))
    };
    let start = Instant::now();
    let (mesh, stats) = texture::build(&positions, &faces, &[], &params, &mut colour)?;
    let secs = start.elapsed().as_secs_f64();
    println!(
        "{} faces, {} threads: {secs:.2} s; texel {:.3e}, {} charts, atlases {:?}, {} chart texels, fill {:.3}, worst stretch {:.3}, {} colour batches",
        mesh.faces.len(),
        rayon::current_num_threads(),
        stats.texel_size,
        stats.chart_count,
        stats.atlas_sizes,
        stats.chart_texels,
        stats.fill_ratio,
        stats.worst_stretch,
        stats.colour_batches
    );
    Ok(())
}
