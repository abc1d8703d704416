//! What the consensus correction did, per photo, in words (for the CLI and the run report) and
//! as data (for `run.json`): which fields the held-out check kept or rejected, which local grids
//! it kept, which photos hit the search limit, how many silhouette samples were used or left
//! out, and which photos were left out for a wrong pose.

use serde::Serialize;

use super::PhotoCorrection;

/// One photo's line of `run.json`.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct PhotoReport {
    pub name: String,
    /// The parametric field was kept (it explained the held-out matches better than none).
    pub field_kept: bool,
    /// Mean capped held-out residual with the field and without it, pixels.
    pub field_check_px: [f64; 2],
    pub local_kept: bool,
    pub local_check_px: [f64; 2],
    pub local_nodes: usize,
    /// The local grids' gauge weight (see `PhotoCorrection::local_gauge`).
    pub local_gauge: f64,
    pub matches: usize,
    /// Coarse searches whose confident minimum lay at the search limit, of those made.
    pub saturated: usize,
    pub searched: usize,
    /// The photo's search limit, pixels (the automatic one, or the widened one where its first
    /// searches saturated; 0 where not recorded).
    pub search_px: f64,
    pub silhouette_used: usize,
    pub silhouette_open_border: usize,
    pub silhouette_inconsistent: usize,
    pub disagreement: f64,
    pub wrong_pose: bool,
    /// The cues the wrong-pose decision weighed, and its score (left out at 1).
    pub pose: super::pose_check::PoseEvidence,
    /// SfM's triangulated observations of the photo (when known), and whether that is weak.
    pub sfm_support: Option<usize>,
    pub weak_support: bool,
}

/// The per-photo data, with the photos' names.
pub fn photo_reports(photos: &[PhotoCorrection], names: &[String]) -> Vec<PhotoReport> {
    photos
        .iter()
        .enumerate()
        .map(|(k, p)| PhotoReport {
            name: names.get(k).cloned().unwrap_or_else(|| format!("photo {k}")),
            field_kept: p.accepted,
            field_check_px: p.check_px,
            local_kept: p.local_accepted,
            local_check_px: p.local_check_px,
            local_nodes: p.local_nodes,
            local_gauge: p.local_gauge,
            matches: p.matches,
            saturated: p.saturated,
            searched: p.attempted,
            search_px: p.search_px,
            silhouette_used: p.silhouette_used,
            silhouette_open_border: p.silhouette_open_border,
            silhouette_inconsistent: p.silhouette_inconsistent,
            disagreement: p.disagreement,
            wrong_pose: p.wrong_pose,
            pose: p.pose,
            sfm_support: p.sfm_support,
            weak_support: p.weak_support,
        })
        .collect()
}

/// A few lines for people: what the check kept and rejected, saturation, silhouettes, poses.
pub fn describe(photos: &[PhotoCorrection], names: &[String], search_px: f64) -> Vec<String> {
    if photos.is_empty() {
        return Vec::new();
    }
    let name = |k: usize| names.get(k).cloned().unwrap_or_else(|| format!("photo {k}"));
    let list = |pred: &dyn Fn(&PhotoCorrection) -> bool| -> Vec<String> {
        photos.iter().enumerate().filter(|(_, p)| pred(p)).map(|(k, _)| name(k)).collect()
    };
    let short = |v: &[String]| {
        if v.len() <= 6 { v.join(", ") } else { format!("{}, … ({} in all)", v[..6].join(", "), v.len()) }
    };
    let n = photos.len();
    let mut out = Vec::new();
    let rejected = list(&|p| !p.accepted && !p.wrong_pose);
    out.push(if rejected.is_empty() {
        format!("check: every photo's field kept ({n} photos; each explained the held-out matches better than none)")
    } else {
        format!(
            "check: fields kept for {} of {n} photos; left as the cameras put them (no field helped on held-out matches): {}",
            n - rejected.len(),
            short(&rejected)
        )
    });
    let locals = photos.iter().filter(|p| p.local_accepted).count();
    out.push(format!(
        "local grids kept for {locals} of {n} photos (gauge weight {:.3}: as weak as the held-out matches confirmed)",
        photos[0].local_gauge
    ));
    let widened = list(&|p| p.search_px > search_px);
    if !widened.is_empty() {
        let to = photos.iter().map(|p| p.search_px).fold(0.0, f64::max);
        out.push(format!(
            "search widened from {search_px:.0} to {to:.0} px (its first searches saturated, or its outline lay beyond the limit) for {}",
            short(&widened)
        ));
    }
    let saturated = list(&|p| p.is_saturated());
    if !saturated.is_empty() {
        let limit = saturated_limit(photos, search_px);
        out.push(format!(
            "saturated: more than a fifth of the confident searches reached the {limit:.0} px search limit in {}; \
             the error may exceed it (raise --search)",
            short(&saturated)
        ));
    }
    let (used, open, bad) = photos.iter().fold((0, 0, 0), |a, p| {
        (a.0 + p.silhouette_used, a.1 + p.silhouette_open_border, a.2 + p.silhouette_inconsistent)
    });
    if used + open + bad > 0 {
        out.push(format!(
            "silhouettes: {used} samples used; {open} outline pixels left out as the scan's open border, \
             {bad} samples dropped as off their photo's consensus"
        ));
    }
    let wrong = list(&|p| p.wrong_pose);
    if !wrong.is_empty() {
        let weak = list(&|p| p.wrong_pose && p.weak_support);
        let also = if weak.is_empty() { String::new() } else { format!(" (weak SfM support too: {})", short(&weak)) };
        out.push(format!("left out for a wrong pose: {}{also}", short(&wrong)));
        for (k, p) in photos.iter().enumerate().filter(|(_, p)| p.wrong_pose && p.pose.score > 0.0) {
            out.push(format!("  {}: {}", name(k), pose_cues(&p.pose)));
        }
    }
    out
}

/// The cues of a wrong-pose decision, in words.
fn pose_cues(e: &super::pose_check::PoseEvidence) -> String {
    let mut cues = vec![format!(
        "colours {:.1} times the typical photo's disagreement ({:.1} deviations above it)",
        e.colour_ratio, e.colour_sigmas
    )];
    if e.support > 0.0 {
        cues.push(format!("SfM support {:.2} of the median photo's", e.support_ratio));
    }
    if e.search > 0.0 {
        cues.push(format!(
            "{:.1} times the median photo's share of saturated searches, {:.0} % of its points at the search limit",
            e.saturation_ratio,
            100.0 * e.at_limit
        ));
    }
    format!("{} (evidence {:.2}; left out at 1)", cues.join("; "), e.score)
}

/// The largest search limit among the saturated photos (`search_px` where none is recorded).
fn saturated_limit(photos: &[PhotoCorrection], search_px: f64) -> f64 {
    photos.iter().filter(|p| p.is_saturated()).map(|p| p.search_px.max(search_px)).fold(search_px, f64::max)
}

/// What the local correction did, besides the colours.
#[derive(Debug, Clone, PartialEq)]
pub struct CorrectionSummary {
    pub mode: super::CorrectionMode,
    /// Consensus: each photo's fitted displacement field.
    pub fields: Vec<super::PhotoField>,
    pub matches: usize,
    pub silhouette_samples: usize,
    pub sizes: super::ResolvedSizes,
    /// The colours before correction (the plain blend), for reports.
    pub blended: Vec<[f32; 3]>,
    pub timings: super::CorrectionTimings,
    /// Consensus: each photo's part (field applied, held-out check, saturation, silhouettes).
    pub photos: Vec<super::PhotoCorrection>,
    /// Bytes of the photos' copies the correction read (whole covered windows, or only the
    /// blocks around the anchors).
    pub copy_bytes: usize,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::correction::PhotoField;
    use crate::correction::local_field::LocalField;

    fn photo(attempted: usize, saturated: usize, search_px: f64) -> PhotoCorrection {
        let field = PhotoField::zero(640, 480);
        PhotoCorrection {
            field,
            fitted: field,
            accepted: true,
            checks: 40,
            check_px: [0.1, 1.0],
            matches: attempted - saturated,
            attempted,
            saturated,
            search_px,
            silhouette_used: 0,
            silhouette_open_border: 0,
            silhouette_inconsistent: 0,
            local_nodes: 0,
            local: LocalField::zero(),
            local_spacing_px: 0.0,
            local_accepted: false,
            local_check_px: [0.0; 2],
            local_gauge: 1.0,
            disagreement: 0.1,
            wrong_pose: false,
            pose: Default::default(),
            sfm_support: None,
            weak_support: false,
        }
    }

    #[test]
    fn widened_and_still_saturated_photos_are_named_with_their_limits() {
        let photos = vec![photo(1000, 10, 16.0), photo(1000, 50, 32.0), photo(1000, 400, 32.0)];
        let names: Vec<String> = ["a.png", "b.png", "c.png"].map(String::from).to_vec();
        let notes = describe(&photos, &names, 16.0);
        let widened = notes.iter().find(|l| l.starts_with("search widened")).expect("a widened line");
        assert!(widened.contains("16 to 32 px") && widened.contains("b.png, c.png"), "{widened}");
        assert!(!widened.contains("a.png"), "{widened}");
        let saturated = notes.iter().find(|l| l.starts_with("saturated")).expect("a saturated line");
        assert!(
            saturated.contains("32 px") && saturated.contains("c.png") && !saturated.contains("b.png"),
            "{saturated}"
        );
        // Nothing widened or saturated: neither line.
        let calm = describe(&photos[..1], &names[..1], 16.0);
        assert!(calm.iter().all(|l| !l.starts_with("search widened") && !l.starts_with("saturated")), "{calm:?}");
        let reports = photo_reports(&photos, &names);
        assert_eq!(reports[1].search_px, 32.0);
    }
}
