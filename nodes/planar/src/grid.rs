//! Row-major raster masks (`w` x `h`, index `j * w + i`): flood fill and connected components.

/// Mark in `seen` every cell reachable from `start` through 4-neighbours for which `pass` holds
/// (`start` included, if it passes), on a w x h row-major grid.
pub fn flood(start: usize, w: usize, h: usize, pass: impl Fn(usize) -> bool, seen: &mut [bool]) {
    if !pass(start) || seen[start] {
        return;
    }
    seen[start] = true;
    let mut stack = vec![start];
    while let Some(k) = stack.pop() {
        let (i, j) = (k % w, k / w);
        let neighbours = [
            (i > 0).then(|| k - 1),
            (i + 1 < w).then(|| k + 1),
            (j > 0).then(|| k - w),
            (j + 1 < h).then(|| k + w),
        ];
        for n in neighbours.into_iter().flatten() {
            if pass(n) && !seen[n] {
                seen[n] = true;
                stack.push(n);
            }
        }
    }
}

/// Connected components (4-neighbour) of a row-major mask.
pub fn components(mask: &[bool], w: usize, h: usize) -> usize {
    let mut seen = vec![false; mask.len()];
    let mut count = 0;
    for s in 0..mask.len() {
        if mask[s] && !seen[s] {
            count += 1;
            flood(s, w, h, |k| mask[k], &mut seen);
        }
    }
    count
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diagonal_neighbours_are_apart() {
        // 1 0 1
        // 0 1 0
        let mask = [true, false, true, false, true, false];
        assert_eq!(components(&mask, 3, 2), 3);
        let mut seen = vec![false; 6];
        flood(0, 3, 2, |k| mask[k], &mut seen);
        assert_eq!(seen, vec![true, false, false, false, false, false]);
        assert_eq!(components(&[true; 6], 3, 2), 1);
    }
}
