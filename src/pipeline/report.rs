//! `report.html` and its figures: what the run did, whether its registration can be trusted
//! (the SfM points' distances to the scan, the coarse search's candidates, the refinement per
//! iteration), what became of each photo, how long each stage took, and everything needed to
//! reproduce it (inputs, versions, settings).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::photo_table::{PhotoRow, photo_rows, write_thumbnails};
use super::registration_check::{candidate_rows, relative_to_final};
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
    let _ = writeln!(
        html,
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>photofuse run</title>\
         <style>{STYLE}</style></head><body>\n\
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
    // The coloured model first: it is what a reader came to judge.
    html.push_str(&super::report_views::write_rendering_section(&figures, a)?);
    if let Some(mesh) = a.texture {
        html.push_str(&super::report_texture::write_texture_section(&figures, mesh, &a.cameras.cameras)?);
    }

    registration_section(&mut html, &figures, summary, a)?;
    photo_section(&mut html, &figures, summary, a)?;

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
        if !crops.is_empty() {
            html.push_str(
            "<h2>Local correction: before | after</h2><p>The regions the correction changed most, each seen from one \
             photo: the plain blend on the left, the corrected colours on the right.</p>\n",
            );
        }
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
    html.push_str(SORT_SCRIPT);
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

/// The page's style.
const STYLE: &str = "body{font-family:sans-serif;max-width:1100px;margin:2em auto}td,th{padding:2px 10px;text-align:left}\
     img{max-width:100%;border:1px solid #ccc}pre{background:#f4f4f4;padding:8px}\
     table.photos img{border:none;max-width:160px}table.photos th{cursor:pointer;background:#eee}\
     table.photos td{vertical-align:middle;border-bottom:1px solid #ddd}.bad{color:#b00020}.note{color:#555}";

/// Sorts a `table.sortable` by the clicked column (`data-sort` when a cell has one, its text
/// otherwise; numbers as numbers), ascending then descending.
const SORT_SCRIPT: &str = r#"<script>
document.querySelectorAll("table.sortable").forEach(function (table) {
  table.querySelectorAll("thead th").forEach(function (th, col) {
    th.addEventListener("click", function () {
      var body = table.tBodies[0];
      var asc = th.getAttribute("data-order") !== "asc";
      table.querySelectorAll("thead th").forEach(function (h) { h.removeAttribute("data-order"); });
      th.setAttribute("data-order", asc ? "asc" : "desc");
      var key = function (row) {
        var cell = row.cells[col];
        var v = cell.hasAttribute("data-sort") ? cell.getAttribute("data-sort") : cell.textContent;
        var n = parseFloat(v);
        return isNaN(n) ? v : n;
      };
      var rows = Array.prototype.slice.call(body.rows);
      rows.sort(function (a, b) {
        var x = key(a), y = key(b);
        var c = (typeof x === "number" && typeof y === "number") ? x - y : String(x).localeCompare(String(y));
        return asc ? c : -c;
      });
      rows.forEach(function (r) { body.appendChild(r); });
    });
  });
});
</script>
"#;

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// Saves a chart, or an error naming its file.
fn save_chart(path: &Path, chart: std::result::Result<image::RgbImage, super::plot::PlotError>) -> Result<()> {
    let img = chart.map_err(|e| Error::io(path, std::io::Error::other(format!("cannot draw the chart: {e}"))))?;
    crate::io::atomic::save_png_atomic(path, &image::DynamicImage::ImageRgb8(img))
}

/// Whether the registration can be trusted: the distances, the coarse candidates, the iterations.
fn registration_section(html: &mut String, figures: &Path, summary: &RunSummary, a: &RunArtifacts<'_>) -> Result<()> {
    let (Some(check), reg) = (a.check, a.registration) else {
        if a.registration.is_none() {
            let _ = writeln!(
                html,
                "<h2>Registration</h2><p>{}: the cameras came without SfM points, so there is nothing to \
                 measure the pose against.</p>",
                esc(&summary.transform_from)
            );
        }
        return Ok(());
    };
    let n = check.distances.len();
    let mut sorted = check.distances.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(n / 2).copied().unwrap_or(0.0);
    let gate = if reg.is_some() {
        format!(" The run requires at least {:.1} %.", 100.0 * a.config.min_fitness)
    } else {
        " (The transform was given, so no minimum was applied.)".to_string()
    };
    let _ = writeln!(
        html,
        "<h2>Registration: can the pose be trusted?</h2>\n<p>{}. Of the {n} SfM points, {:.1} % lie within \
         {:.4e} scan units (1 % of the scan's size) of a scan vertex; the median distance is {:.3e}.{gate}</p>\n\
         <p class=\"note\">A trustworthy pose gives a tall peak near zero, well left of the red line, and few \
         points in the grey bar: SfM points off the object (background, stray matches) land there.</p>\n\
         <img src=\"report/registration_distances.png\" alt=\"histogram of the SfM points' distances to the scan\">",
        esc(&summary.transform_from),
        100.0 * check.near_fraction(),
        check.threshold,
        median
    );
    save_chart(
        &figures.join("registration_distances.png"),
        super::plot::distance_histogram(&check.histogram(), 760, 360),
    )?;
    let Some(r) = reg else { return Ok(()) };

    let rows = candidate_rows(r);
    if !rows.is_empty() {
        save_chart(&figures.join("coarse_candidates.png"), super::plot::candidate_scores(&rows, 760, 320))?;
        html.push_str(
            "<h3>Coarse alignment</h3><p class=\"note\">The automatic search's start poses, the chosen one first. \
             A clear decision has the chosen pose well below the others; a runner-up close in score but far in \
             rotation (180° about an axis, say) means the object's shape barely fixes its turn: check the \
             crops below, or give <code>--transform</code>.</p>\n\
             <img src=\"report/coarse_candidates.png\" alt=\"scores of the coarse alignment's candidates\">\n\
             <table><tr><th>candidate</th><th>coarse score</th><th>final score</th><th>rotation from the chosen</th>\
             <th>scale / chosen</th></tr>",
        );
        for (k, c) in rows.iter().enumerate() {
            let _ = write!(
                html,
                "<tr><td>#{}{}</td><td>{:.4e}</td><td>{}</td><td>{:.1}°</td><td>{:.4}</td></tr>",
                k + 1,
                if c.chosen { " (chosen)" } else { "" },
                c.coarse_score,
                c.final_score.map(|s| format!("{s:.4e}")).unwrap_or_else(|| "–".into()),
                c.rotation_from_chosen_deg,
                c.scale_ratio
            );
        }
        html.push_str("</table>\n");
    }

    let rmse = relative_to_final(&r.rmse_history);
    let scale = relative_to_final(&r.scale_history);
    if !rmse.is_empty() && !scale.is_empty() {
        let last = |v: &[f64]| v.iter().rev().copied().find(|x| x.is_finite()).unwrap_or(f64::NAN);
        let finals = (last(&r.rmse_history), last(&r.scale_history));
        save_chart(
            &figures.join("sicp_iterations.png"),
            super::plot::iteration_series(&rmse, &scale, finals, 900, 320),
        )?;
        let _ = writeln!(
            html,
            "<h3>Refinement (SICP)</h3><p>{} iterations, stop: {}. Fitness {:.3} at the final inlier distance \
             {:.3e}; RMSE {:.4e} scan units; scale {:.6e}{}.</p>\n<p class=\"note\">Per iteration, the RMS \
             distance of the SfM points within that iteration's inlier distance, and the scale, each divided by \
             its final value: both should settle on 1. The iterations match against a sample of the scan, so \
             their RMSE ends above the RMSE against the whole scan given here.</p>\n\
             <img src=\"report/sicp_iterations.png\" alt=\"RMSE and scale per refinement iteration\">",
            r.iterations,
            r.stop_reason.as_str(),
            r.fitness,
            r.inlier_distance,
            r.rmse,
            r.target_from_source.scale,
            if r.scale_at_bound { " <span class=\"bad\">(on a bound of the scale range)</span>" } else { "" }
        );
    }
    Ok(())
}

/// One row a photo: thumbnail, registration, SfM support, left out, correction, share coloured.
fn photo_section(html: &mut String, figures: &Path, summary: &RunSummary, a: &RunArtifacts<'_>) -> Result<()> {
    let rows = photo_rows(a.all_photos, a.cameras, a.photo_paths, &summary.sfm_support, a.field);
    if rows.is_empty() {
        return Ok(());
    }
    let thumbs = write_thumbnails(&figures.join("thumbs"), &rows)?;
    html.push_str(
        "<h2>Photos</h2><p class=\"note\">One row a photo of the folder (click a heading to sort). SfM support: \
         the triangulated observations SfM gave the photo. Field: the RMS displacement over the photo of the \
         correction's smooth field as applied / as fitted (a field the held-out check rejected is not \
         applied). Saturated: searches that reached the search limit, of those made. Coloured: the share of \
         the scan's points the photo contributed colour to.</p>\n<table class=\"photos sortable\"><thead><tr>\
         <th>photo</th><th>name</th><th>registered</th><th>SfM support</th><th>left out</th><th>field (px)</th>\
         <th>local grid</th><th>saturated</th><th>coloured</th></tr></thead><tbody>\n",
    );
    for (row, thumb) in rows.iter().zip(&thumbs) {
        photo_row_html(html, row, thumb);
    }
    html.push_str("</tbody></table>\n");
    Ok(())
}

fn photo_row_html(html: &mut String, row: &PhotoRow, thumb: &str) {
    let dash = || "–".to_string();
    let support = match row.sfm_support {
        Some(s) if row.weak_support => format!("<span class=\"bad\">{s} (weak)</span>"),
        Some(s) => s.to_string(),
        None => dash(),
    };
    let field = match (row.field_px, row.field_kept) {
        (Some([applied, fitted]), Some(kept)) => {
            format!("{applied:.2} / {fitted:.2}{}", if kept { "" } else { " (rejected)" })
        }
        _ => dash(),
    };
    let local = match (row.local_kept, row.local_nodes) {
        (Some(true), Some(n)) => format!("kept ({n} nodes)"),
        (Some(false), Some(n)) => format!("not kept ({n} nodes)"),
        _ => dash(),
    };
    let (saturated, saturated_key) = match row.saturation {
        Some((s, n, flag)) => {
            let text = format!("{s} of {n}");
            (if flag { format!("<span class=\"bad\">{text}</span>") } else { text }, s as f64 / n.max(1) as f64)
        }
        None => (dash(), -1.0),
    };
    let _ = writeln!(
        html,
        "<tr><td><img src=\"report/thumbs/{}\" alt=\"{}\"></td><td>{}</td><td data-sort=\"{}\">{}</td>\
         <td data-sort=\"{}\">{support}</td><td>{}</td><td data-sort=\"{}\">{field}</td><td>{local}</td>\
         <td data-sort=\"{saturated_key}\">{saturated}</td><td data-sort=\"{}\">{}</td></tr>",
        esc(thumb),
        esc(&row.name),
        esc(&row.name),
        row.camera.is_some() as u8,
        if row.camera.is_some() { "yes" } else { "<span class=\"bad\">no</span>" },
        row.sfm_support.map_or(-1.0, |s| s as f64),
        row.left_out.as_deref().map(|w| format!("<span class=\"bad\">{}</span>", esc(w))).unwrap_or_default(),
        row.field_px.map_or(-1.0, |f| f[0]),
        row.coloured_share.unwrap_or(-1.0),
        row.coloured_share.map(|s| format!("{:.1} %", 100.0 * s)).unwrap_or_else(dash)
    );
}
