//! `report.html` and its figures: what the run did, how long each stage took, and everything
//! needed to reproduce it (inputs, versions, settings).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::{RunArtifacts, RunProgress, RunSummary};
use crate::error::{Error, Result};
use crate::projection::Photo;

/// Photos whose weight masks the report shows.
const WEIGHT_MASKS: usize = 3;

/// Writes `report.html` and `report/` into `dir`; returns their names.
pub(crate) fn write_report(
    dir: &Path,
    summary: &RunSummary,
    a: &RunArtifacts<'_>,
    progress: &(dyn Fn(RunProgress) + Sync),
) -> Result<Vec<PathBuf>> {
    progress(RunProgress { stage: "writing the report", fraction: 0.0 });
    let figures = dir.join("report");
    std::fs::create_dir_all(&figures).map_err(|e| Error::io(&figures, e))?;
    let mut html = String::new();
    let esc = |s: &str| s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;");
    let _ = writeln!(
        html,
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>photofuse run</title>\
         <style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto}}td,th{{padding:2px 10px;text-align:left}}\
         img{{max-width:100%;border:1px solid #ccc}}pre{{background:#f4f4f4;padding:8px}}</style></head><body>\n\
         <h1>photofuse run</h1>\n<p>photofuse {}{}. Scan <code>{}</code> ({} points, {} faces); photos <code>{}</code> ({}).</p>",
        esc(&summary.photofuse_version),
        summary.colmap_version.as_deref().map(|v| format!(", {}", esc(v))).unwrap_or_default(),
        esc(&summary.scan.display().to_string()),
        summary.scan_points,
        summary.scan_faces,
        esc(&summary.images.display().to_string()),
        summary.photos
    );
    let _ = writeln!(
        html,
        "<h2>Result</h2><table>\
         <tr><th>cameras</th><td>{}</td></tr>\
         <tr><th>registered photos</th><td>{} of {}{}</td></tr>\
         <tr><th>scan from cameras</th><td>{}; scale {:.6e}{}{}</td></tr>\
         <tr><th>coloured points</th><td>{} of {}</td></tr>\
         <tr><th>local correction</th><td>{}: {} matches, mean displacement {:.2} px{}</td></tr></table>",
        esc(&summary.cameras_from),
        summary.registered_photos,
        summary.photos,
        if summary.unregistered_photos.is_empty() {
            String::new()
        } else {
            format!(" (left out: {})", esc(&summary.unregistered_photos.join(", ")))
        },
        esc(&summary.transform_from),
        summary.scale,
        summary
            .near_fraction
            .map(|f| format!(", {:.1} % of the SfM points within 1 % of the scan's size of it", 100.0 * f))
            .unwrap_or_default(),
        summary.rmse.map(|r| format!(", RMSE {r:.4e}")).unwrap_or_default(),
        summary.coloured_points,
        summary.scan_points,
        esc(&summary.correction),
        summary.correction_matches,
        summary.mean_displacement_px,
        summary.correction_notes.iter().map(|l| format!("<br>{}", esc(l))).collect::<String>()
    );
    let t = &summary.times;
    html.push_str("<h2>Stage times</h2><table>");
    for (name, s) in [
        ("read scan", t.read_scan),
        ("equalise", t.equalize),
        ("SfM (COLMAP)", t.sfm),
        ("registration (SICP)", t.register),
        ("colour projection", t.colorize),
        ("local correction", t.correction),
    ] {
        let _ = write!(html, "<tr><th>{name}</th><td>{s:.2} s</td></tr>");
    }
    html.push_str("</table>\n");

    // SICP convergence.
    if let Some(r) = a.registration
        && !r.energy_history.is_empty()
    {
        let path = figures.join("sicp_convergence.png");
        let img = super::plot::line_plot(&r.energy_history, 640, 320);
        crate::io::atomic::save_png_atomic(&path, &image::DynamicImage::ImageRgb8(img))?;
        let _ = writeln!(
            html,
            "<h2>SICP convergence</h2><p>Robust energy per refinement iteration (log scale, one grid line per decade); \
             {} iterations, stop: {}.</p><img src=\"report/sicp_convergence.png\">",
            r.iterations,
            r.stop_reason.as_str()
        );
    }

    // Before/after crops of the correction.
    if let Some(c) = &a.field.correction {
        let crops = crate::correction::report::write_report(
            &figures,
            (&a.scan.cloud.points, (!a.scan.faces.is_empty()).then_some(a.scan.faces.as_slice())),
            &a.cameras.cameras,
            &c.blended,
            &a.field.colors,
            &a.field.n_photos,
            4,
        )?;
        html.push_str(
            "<h2>Local correction: before | after</h2><p>The regions the correction changed most, each seen from one \
             photo: the plain blend on the left, the corrected colours on the right.</p>\n",
        );
        for crop in &crops {
            let name = crop.path.file_name().unwrap_or_default().to_string_lossy().into_owned();
            let _ = writeln!(
                html,
                "<p>{} (tile at {}, {}; mean change {:.3})<br><img src=\"report/{}\"></p>",
                esc(&a.cameras.cameras[crop.photo].name),
                crop.origin[0],
                crop.origin[1],
                crop.mean_change,
                esc(&name)
            );
        }
    }

    // Weight masks of the first photos.
    let masks = weight_masks(&figures, a)?;
    if !masks.is_empty() {
        html.push_str("<h2>Weight masks</h2><p>Per-pixel quality (angle × depth edges × border × mask) of the first photos.</p>\n");
        for (name, file) in masks {
            let _ = writeln!(html, "<p>{}<br><img src=\"report/{}\"></p>", esc(&name), esc(&file));
        }
    }

    let settings = serde_json::to_string_pretty(&summary.settings).unwrap_or_default();
    let _ = writeln!(html, "<h2>Settings</h2><pre>{}</pre>", esc(&settings));
    if !summary.warnings.is_empty() {
        html.push_str("<h2>Warnings</h2><ul>");
        for w in &summary.warnings {
            let _ = write!(html, "<li>{}</li>", esc(w));
        }
        html.push_str("</ul>\n");
    }
    html.push_str("</body></html>\n");
    crate::io::atomic::write_atomic(&dir.join("report.html"), |w| {
        use std::io::Write;
        w.write_all(html.as_bytes())
    })?;
    Ok(vec!["report.html".into(), "report".into()])
}

/// The weight masks of the first [`WEIGHT_MASKS`] photos: (photo name, file in `dir`).
fn weight_masks(dir: &Path, a: &RunArtifacts<'_>) -> Result<Vec<(String, String)>> {
    let n = a.cameras.cameras.len().min(WEIGHT_MASKS);
    let mut photos = Vec::with_capacity(n);
    for (camera, path) in a.cameras.cameras.iter().zip(a.photo_paths).take(n) {
        let mut p = Photo::load(camera.clone(), path)?;
        if let Some(m) = &a.config.masks {
            p.load_mask(&crate::io::photo_files::mask_path(m, path)?)?;
        }
        photos.push(p);
    }
    let faces = (!a.scan.faces.is_empty()).then_some(a.scan.faces.as_slice());
    let normals = a.coloured.cloud.normals.clone().unwrap_or_default();
    let params = &a.config.projection;
    let maps = crate::projection::photo_maps(&a.scan.cloud.points, &normals, faces, &photos, params)?;
    let mut out = Vec::new();
    for (photo, map) in photos.iter().zip(&maps) {
        let stem = Path::new(&photo.camera.name).file_stem().unwrap_or_default().to_string_lossy().into_owned();
        let file = format!("weights_{stem}.png");
        crate::projection::weights::write_weight_mask(&dir.join(&file), photo, map, params)?;
        out.push((photo.camera.name.clone(), file));
    }
    Ok(out)
}
