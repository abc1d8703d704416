//! `photofuse render`: pictures of a scan from views around it or from cameras, with photofuse's
//! CPU renderer (`photofuse::render`).

use std::path::PathBuf;

use photofuse::io::{cameras, ply, transform_json};
use photofuse::render::views::{self, OrbitParams};
use photofuse::render::{self, Model, RenderParams, Shading};
use photofuse::{Error, Result};

#[derive(clap::Args)]
pub struct RenderArgs {
    /// The model: a PLY mesh (faces rasterised) or cloud (points splatted), with vertex colours
    /// (one without them is rendered shaded, with a note).
    #[arg(long)]
    scan: PathBuf,
    /// The folder for the PNGs (created when missing).
    #[arg(long)]
    out: PathBuf,
    /// Views around the model, at least 1 (default: 6, or none when --camera is given).
    #[arg(long)]
    views: Option<usize>,
    /// A camera set (COLMAP model folder, Bundler .out with its list.txt, MeshLab .mlp): one
    /// image per camera, as it sees the model (lens distortion included). May be repeated.
    #[arg(long = "camera", value_name = "FILE")]
    cameras: Vec<PathBuf>,
    /// Move the --camera sets into the scan's frame with this transform (a `register` result).
    #[arg(long, requires = "cameras")]
    transform: Option<PathBuf>,
    /// Width of the views around the model (height 3/4 of it), and the largest width of a
    /// camera's image (a larger one is scaled down, a smaller one kept).
    #[arg(long, default_value_t = 1024, value_name = "PX")]
    width: u32,
    /// The bare geometry in grey, lit by a headlight, instead of the vertex colours.
    #[arg(long)]
    shaded: bool,
    /// The model's up direction for the views around it, X,Y,Z (default: the mean up of the
    /// --camera cameras, else 0,0,1).
    #[arg(long, value_parser = parse_direction, value_name = "X,Y,Z")]
    up: Option<[f64; 3]>,
    /// Samples per pixel side (1 to 4; 2 smooths edges).
    #[arg(long, default_value_t = 2)]
    samples: u32,
    /// A transparent background instead of white.
    #[arg(long)]
    transparent: bool,
}

fn parse_direction(s: &str) -> std::result::Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').collect();
    if parts.len() != 3 {
        return Err(format!("expected X,Y,Z, got `{s}`"));
    }
    let mut v = [0.0; 3];
    for (k, p) in parts.iter().enumerate() {
        v[k] = p.trim().parse().map_err(|_| format!("`{p}` is not a number"))?;
    }
    Ok(v)
}

pub fn run_render(args: &RenderArgs) -> Result<()> {
    if args.views == Some(0) {
        return Err(Error::invalid_param(
            "--views",
            "must be at least 1 (leave it out with --camera for the cameras' views only)",
        ));
    }
    if args.width == 0 {
        return Err(Error::invalid_param("--width", "must be at least 1 pixel"));
    }
    let what = args.scan.display().to_string();
    let data = ply::read_ply(&args.scan)?;
    let model = Model::from_ply(&what, &data)?;
    let shading = if args.shaded || model.colors().is_none() {
        if !args.shaded {
            eprintln!("photofuse: note: {what} has no vertex colours: rendering the shaded geometry");
        }
        Shading::Geometry
    } else {
        Shading::Colour
    };
    let params = RenderParams {
        shading,
        background: if args.transparent { [255, 255, 255, 0] } else { [255, 255, 255, 255] },
        samples_per_side: args.samples,
        ..RenderParams::default()
    };
    params.validate().map_err(|e| Error::invalid_param("--samples", e.to_string()))?;
    let target_from_source = args.transform.as_deref().map(transform_json::read_transform).transpose()?;
    let mut photo_cameras = Vec::new();
    for path in &args.cameras {
        let (set, warnings) = cameras::read_camera_set(path)?;
        for w in &warnings {
            eprintln!("photofuse: warning: {w}");
        }
        let set = match &target_from_source {
            Some(t) => set.transformed(t),
            None => set,
        };
        if set.cameras.is_empty() {
            return Err(Error::invalid_param("--camera", format!("{} holds no cameras", path.display())));
        }
        photo_cameras.extend(set.cameras);
    }

    let n_views = args.views.unwrap_or(if args.cameras.is_empty() { 6 } else { 0 });
    let mut jobs: Vec<(String, photofuse::camera::Camera)> = Vec::new();
    if n_views > 0 {
        let (centre, radius) = model.bounding_sphere();
        let up = args.up.or_else(|| views::up_from_cameras(&photo_cameras)).unwrap_or([0.0, 0.0, 1.0]);
        let orbit = OrbitParams {
            views: n_views,
            width: args.width,
            height: (args.width * 3 / 4).max(1),
            up,
            ..Default::default()
        };
        // The orbit's parameters are the arguments; its model is the scan.
        let cams = views::orbit_cameras(centre, radius, &orbit).map_err(|e| match e {
            Error::InvalidParam { name, reason } if name == "model" => Error::invalid_param(&what, reason),
            Error::InvalidParam { name, reason } => Error::invalid_param(format!("--{name}"), reason),
            other => other,
        })?;
        jobs.extend(cams.into_iter().map(|c| (format!("{}.png", c.name), c)));
    }
    for (k, c) in photo_cameras.iter().enumerate() {
        let stem = std::path::Path::new(&c.name).file_stem().unwrap_or_default().to_string_lossy().into_owned();
        jobs.push((format!("camera_{k:02}_{stem}.png"), views::fit_width(c, args.width)));
    }

    std::fs::create_dir_all(&args.out).map_err(|e| Error::io(&args.out, e))?;
    for (name, camera) in &jobs {
        let r = render::render(&model, camera, &params)?;
        let path = args.out.join(name);
        let img = if args.transparent {
            image::DynamicImage::ImageRgba8(r.image)
        } else {
            image::DynamicImage::ImageRgb8(r.rgb())
        };
        photofuse::io::atomic::save_png_atomic(&path, &img)?;
        println!(
            "wrote {} ({}x{}, {})",
            path.display(),
            camera.width,
            camera.height,
            match shading {
                Shading::Colour => "vertex colours",
                Shading::Geometry => "shaded geometry",
            }
        );
    }
    println!("rendered {} image(s) of {} into {}", jobs.len(), what, args.out.display());
    Ok(())
}
