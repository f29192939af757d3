//! What the report's mesh budget costs: a mesh file decimated by vertex clustering to a few
//! triangle targets, with the encoded size and how far the original vertices end up from the
//! kept ones.
//!
//! ```sh
//! cargo run --release --example mesh_budget -- MESH.dae [TARGET …]
//! ```

use std::path::PathBuf;

use spacemanip::present::mesh;

fn main() {
    let mut args = std::env::args().skip(1);
    let Some(path) = args.next().map(PathBuf::from) else {
        eprintln!("usage: mesh_budget MESH [TARGET …]");
        std::process::exit(2);
    };
    let targets: Vec<usize> = args.map(|a| a.parse().expect("a triangle count")).collect();
    let parts = mesh::load(&path).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(2);
    });
    let part = mesh::Part {
        positions: parts.iter().flat_map(|p| p.positions.clone()).collect(),
        triangles: {
            let mut offset = 0;
            let mut t = Vec::new();
            for p in &parts {
                t.extend(p.triangles.iter().map(|x| x.map(|i| i + offset)));
                offset += p.positions.len() as u32;
            }
            t
        },
        color: None,
    };
    let (lo, hi) = part.bounds();
    let diag = (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f32>().sqrt();
    println!(
        "{}: {} triangles, {} vertices, bounding box diagonal {:.1} mm, {} bytes encoded",
        path.display(),
        part.triangles.len(),
        part.positions.len(),
        1e3 * diag,
        mesh::encoded_bytes(&part)
    );
    println!("target  kept  bytes  max_vertex_distance_mm");
    for target in targets {
        let d = mesh::decimate(&part, target);
        // The farthest an original vertex is from the nearest kept one (brute force).
        let worst = part
            .positions
            .iter()
            .map(|p| {
                d.positions
                    .iter()
                    .map(|q| (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f32>())
                    .fold(f32::INFINITY, f32::min)
                    .sqrt()
            })
            .fold(0.0f32, f32::max);
        println!(
            "{target:>6}  {:>4}  {:>6}  {:.2}",
            d.triangles.len(),
            mesh::encoded_bytes(&d),
            1e3 * worst
        );
    }
}
