//! Each point's best photos, kept by the projection for the correction: photo index, weight
//! and projected pixel (level 0), the K heaviest per point, sorted by weight.

/// One photo's view of a point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// Photo index; [`Observation::NONE`] for an empty slot.
    pub photo: u16,
    pub weight: f32,
    /// Projected pixel (internal convention) with the cameras as given.
    pub pixel: [f32; 2],
    /// Distance from `pixel` to the nearest depth edge of the photo (its outline or a jump in
    /// depth), whole pixels, saturating; [`Observation::FAR`] where the projection kept no
    /// depth-edge map. A block compared around the pixel sees only the scan's surface within it.
    pub edge_px: u16,
}

impl Observation {
    pub const NONE: u16 = u16::MAX;
    /// `edge_px` when the distance is not known (or beyond what a `u16` holds).
    pub const FAR: u16 = u16::MAX;
    const EMPTY: Observation =
        Observation { photo: Observation::NONE, weight: 0.0, pixel: [0.0; 2], edge_px: Observation::FAR };

    /// The distance to the nearest depth edge as [`Observation::edge_px`] holds it.
    pub fn edge_px_of(distance: Option<f64>) -> u16 {
        match distance {
            Some(d) if d.is_finite() => d.max(0.0).floor().min(u16::MAX as f64) as u16,
            _ => Observation::FAR,
        }
    }
}

/// K slots per point.
#[derive(Debug, Clone, PartialEq)]
pub struct Observations {
    k: usize,
    slots: Vec<Observation>,
}

impl Observations {
    /// Empty slots for `n` points, `k` ≥ 1 each.
    pub fn new(n: usize, k: usize) -> Self {
        let k = k.max(1);
        Observations { k, slots: vec![Observation::EMPTY; n * k] }
    }

    pub fn per_point(&self) -> usize {
        self.k
    }

    pub fn len(&self) -> usize {
        self.slots.len() / self.k
    }

    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// The slots of every point, `k` each, for parallel filling with [`insert`].
    pub fn slots_mut(&mut self) -> std::slice::ChunksMut<'_, Observation> {
        self.slots.chunks_mut(self.k)
    }

    /// The same, in parallel.
    pub fn par_slots_mut(&mut self) -> rayon::slice::ChunksMut<'_, Observation> {
        use rayon::prelude::*;
        self.slots.par_chunks_mut(self.k)
    }

    /// Point `i`'s observations, heaviest first (after [`Observations::finish`]).
    pub fn of(&self, i: usize) -> &[Observation] {
        let s = &self.slots[i * self.k..(i + 1) * self.k];
        let used = s.iter().take_while(|o| o.photo != Observation::NONE).count();
        &s[..used]
    }

    /// Sorts each point's slots by weight, heaviest first, ties by photo index, empty slots last.
    pub fn finish(&mut self) {
        for s in self.slots.chunks_mut(self.k) {
            s.sort_by(|a, b| {
                (a.photo == Observation::NONE)
                    .cmp(&(b.photo == Observation::NONE))
                    .then(b.weight.total_cmp(&a.weight))
                    .then(a.photo.cmp(&b.photo))
            });
        }
    }
}

/// Offers `obs` to one point's slots: it takes a free slot, or replaces the lightest one when it
/// is heavier (photos arrive in index order, so ties keep the earlier photo).
#[inline]
pub fn insert(slots: &mut [Observation], obs: Observation) {
    let mut lightest = 0;
    for (k, s) in slots.iter().enumerate() {
        if s.photo == Observation::NONE {
            slots[k] = obs;
            return;
        }
        if s.weight < slots[lightest].weight {
            lightest = k;
        }
    }
    if obs.weight > slots[lightest].weight {
        slots[lightest] = obs;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_heaviest_sorted() {
        let mut o = Observations::new(2, 3);
        let weights = [0.5, 0.2, 0.9, 0.2, 0.7];
        for (p, &w) in weights.iter().enumerate() {
            let slots = o.slots_mut().next().unwrap();
            insert(
                slots,
                Observation { photo: p as u16, weight: w, pixel: [p as f32, 0.0], edge_px: Observation::FAR },
            );
        }
        o.finish();
        let photos: Vec<u16> = o.of(0).iter().map(|x| x.photo).collect();
        assert_eq!(photos, [2, 4, 0]);
        assert!(o.of(1).is_empty());
    }
}
