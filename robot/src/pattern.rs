//! The localization pattern of the paper's figure 2, as built here: a bar code of five black
//! bars on a white board, on the wall x = 0 of the world, centred on the world's y = 0.
//!
//! Three of its edges are the landmarks: A at y = -a, M at y = 0 and B at y = +b, with
//! a = b = 200 mm. Seen from the robot (which stands at negative x, facing +x, so that +y is
//! on its left), from left to right:
//!
//! | bar | from y (mm) | to y (mm) | width | landmark edge |
//! |---|---|---|---|---|
//! | 1 | 264 | 200 | 64 | its right edge is B (y = +200) |
//! | 2 | 160 | 128 | 32 | |
//! | 3 | 96 | 0 | 96 | its right edge is M (y = 0) |
//! | 4 | -104 | -136 | 32 | |
//! | 5 | -200 | -264 | 64 | its left edge is A (y = -200) |
//!
//! The widths (2 : 1 : 3 : 1 : 2 in units of 32 mm) and the gaps between them are all
//! different from their mirror images, so a detector can tell the pattern's left from its right
//! and find the landmarks from the ratios of run lengths, at any distance. The board is 600 mm
//! wide (y from -300 to +300) and spans heights 100 to 400 mm above the floor: large enough to
//! be resolved from 2.6 m (a + b = 400 mm is 32 pixels there) and small enough for A and B to
//! fit in one image from 0.6 m (they span 37 degrees of the camera's 56.9).

/// Landmark distances a (A to M) and b (M to B), millimetres.
pub const A_MM: f64 = 200.0;
pub const B_MM: f64 = 200.0;

/// Landmark edges along the wall (world y, mm): A, M, B.
pub const LANDMARKS_MM: [f64; 3] = [-A_MM, 0.0, B_MM];

/// The black bars as (lower y, upper y), millimetres, in increasing y.
pub const BARS_MM: [(f64, f64); 5] = [(-264.0, -200.0), (-136.0, -104.0), (0.0, 96.0), (128.0, 160.0), (200.0, 264.0)];

/// The white board carrying the bars.
pub const BOARD_Y_MM: (f64, f64) = (-300.0, 300.0);
pub const BOARD_Z_MM: (f64, f64) = (100.0, 400.0);

/// Gray levels the camera sees, before noise.
pub const BLACK: f32 = 25.0;
pub const WHITE: f32 = 230.0;
pub const WALL: f32 = 160.0;
pub const BEYOND: f32 = 60.0;

/// The wall's gray-level profile along y, as breakpoints: from each y on (mm), the level.
/// Lets the camera integrate the profile exactly over a blurred pixel's footprint.
#[derive(Debug, Clone)]
pub struct Profile {
    starts: Vec<f64>,
    levels: Vec<f32>,
    /// Integral of the level from `starts[0]` to `starts[i]`.
    cumulative: Vec<f64>,
}

impl Profile {
    pub fn of_pattern() -> Self {
        let mut starts = vec![f64::NEG_INFINITY, BOARD_Y_MM.0];
        let mut levels = vec![WALL, WHITE];
        for (low, high) in BARS_MM {
            starts.push(low);
            levels.push(BLACK);
            starts.push(high);
            levels.push(WHITE);
        }
        starts.push(BOARD_Y_MM.1);
        levels.push(WALL);
        // Integrals are taken from the board's left edge; left of it the level is the wall's.
        let mut cumulative = vec![0.0; starts.len()];
        for i in 2..starts.len() {
            cumulative[i] = cumulative[i - 1] + (starts[i] - starts[i - 1]) * levels[i - 1] as f64;
        }
        Self { starts, levels, cumulative }
    }

    /// The integral up to y, which lies in `segment`.
    #[inline]
    fn integral_in(&self, segment: usize, y: f64) -> f64 {
        if segment == 0 {
            return (y - self.starts[1]) * self.levels[0] as f64;
        }
        self.cumulative[segment] + (y - self.starts[segment]) * self.levels[segment] as f64
    }

    /// The segment y lies in, searched from `cursor` on, which is left at the segment found:
    /// neighbouring pixels find theirs in a step or two.
    #[inline]
    fn segment_near(&self, y: f64, cursor: &mut usize) -> usize {
        let last = self.starts.len() - 1;
        let mut i = (*cursor).min(last);
        while i > 0 && y < self.starts[i] {
            i -= 1;
        }
        while i < last && y >= self.starts[i + 1] {
            i += 1;
        }
        *cursor = i;
        i
    }

    /// The mean level over [low, high] (low <= high), each end's segment searched from its
    /// cursor. A span within one segment has that segment's level, with no integral to take:
    /// most of a pixel row lies inside a bar or between two.
    #[inline]
    pub fn mean_near(&self, low: f64, high: f64, cursors: &mut [usize; 2]) -> f32 {
        let i = self.segment_near(low, &mut cursors[0]);
        let j = self.segment_near(high, &mut cursors[1]);
        if i == j || high - low < 1e-9 {
            return self.levels[i];
        }
        ((self.integral_in(j, high) - self.integral_in(i, low)) / (high - low)) as f32
    }
}

/// The profile looked up from scratch, with no cursors: the tests' reference for `mean_near`.
#[cfg(test)]
impl Profile {
    /// The segment y lies in.
    fn segment(&self, y: f64) -> usize {
        self.starts.partition_point(|&s| s <= y).saturating_sub(1)
    }

    /// Integral of the level from the board's left edge to y (negative left of it).
    fn integral(&self, y: f64) -> f64 {
        self.integral_in(self.segment(y), y)
    }

    /// The level at y.
    fn level(&self, y: f64) -> f32 {
        self.levels[self.segment(y)]
    }

    /// The mean level over [y0, y1] (in either order).
    fn mean(&self, y0: f64, y1: f64) -> f32 {
        let (low, high) = if y0 <= y1 { (y0, y1) } else { (y1, y0) };
        if high - low < 1e-9 {
            return self.level(low);
        }
        ((self.integral(high) - self.integral(low)) / (high - low)) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn landmarks_are_bar_edges() {
        assert_eq!(BARS_MM[0].1, LANDMARKS_MM[0]);
        assert_eq!(BARS_MM[2].0, LANDMARKS_MM[1]);
        assert_eq!(BARS_MM[4].0, LANDMARKS_MM[2]);
    }

    #[test]
    fn profile_levels_and_means() {
        let p = Profile::of_pattern();
        assert_eq!(p.level(-400.0), WALL);
        assert_eq!(p.level(-280.0), WHITE);
        assert_eq!(p.level(-250.0), BLACK);
        assert_eq!(p.level(50.0), BLACK);
        assert_eq!(p.level(350.0), WALL);
        // Half on bar 3, half on the white before it.
        assert!((p.mean(-10.0, 10.0) - 0.5 * (BLACK + WHITE)).abs() < 1e-3);
        assert!((p.mean(-310.0, -290.0) - 0.5 * (WALL + WHITE)).abs() < 1e-3);
        assert!((p.mean(10.0, 10.0) - BLACK).abs() < 1e-6);
        // From any cursors, the same means as from scratch.
        let mut cursors = [7, 0];
        for (low, high) in [(-500.0, -250.0), (-250.0, 0.5), (10.0, 20.0), (99.0, 240.0), (-301.0, 320.0), (5.0, 5.0)] {
            let near = p.mean_near(low, high, &mut cursors);
            assert!((near - p.mean(low, high)).abs() < 1e-4, "[{low}, {high}]: {near} against {}", p.mean(low, high));
        }
    }
}
