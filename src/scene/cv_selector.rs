//! Which CVs a scene event or muscle names: a list of indices, a name (`all`, `top`, ...) or a
//! grid range, resolved against a lattice's dims; an empty selection or a CV that does not
//! exist is an error naming the field.

use serde::{Deserialize, Serialize};

use crate::{Error, Result};

/// Which CVs: a list of indices, a name (`all`, `top`, `bottom`, `left`, `right`, `front`,
/// `back`), or a grid range `{ i = 1, j = [2, 3] }` (omitted axes take every index).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum CvSelector {
    List(Vec<usize>),
    Name(String),
    Grid(GridSelector),
}

impl Default for CvSelector {
    fn default() -> Self {
        CvSelector::Name("all".into())
    }
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridSelector {
    pub i: Option<IndexRange>,
    pub j: Option<IndexRange>,
    pub k: Option<IndexRange>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum IndexRange {
    One(usize),
    Span([usize; 2]),
}

impl CvSelector {
    /// The selected CV indices of a lattice with `dims`, in index order.
    pub fn resolve(&self, field: &str, dims: [usize; 3]) -> Result<Vec<usize>> {
        let [nx, ny, nz] = dims;
        let count = nx * ny * nz;
        let ijk = |index: usize| crate::ffd::lattice::cv_ijk(dims, index);
        let chosen: Vec<usize> = match self {
            CvSelector::List(list) => {
                if let Some(bad) = list.iter().find(|&&c| c >= count) {
                    return Err(Error::field(
                        "scene",
                        field,
                        format!("CV {bad} does not exist (the lattice has {count})"),
                    ));
                }
                list.clone()
            }
            CvSelector::Name(name) => {
                let pick = |axis: usize, value: usize| {
                    (0..count).filter(|&c| ijk(c)[axis] == value).collect()
                };
                match name.as_str() {
                    "all" => (0..count).collect(),
                    "top" => pick(1, ny - 1),
                    "bottom" => pick(1, 0),
                    "left" => pick(0, 0),
                    "right" => pick(0, nx - 1),
                    "back" => pick(2, 0),
                    "front" => pick(2, nz - 1),
                    other => {
                        return Err(Error::field(
                            "scene",
                            field,
                            format!(
                                "unknown CV set `{other}`: use all, top, bottom, left, right, front, back, a list or {{i, j, k}}"
                            ),
                        ));
                    }
                }
            }
            CvSelector::Grid(grid) => {
                let within = |range: &Option<IndexRange>, value: usize| match range {
                    None => true,
                    Some(IndexRange::One(v)) => value == *v,
                    Some(IndexRange::Span([a, b])) => (*a..=*b).contains(&value),
                };
                (0..count)
                    .filter(|&c| {
                        let [i, j, k] = ijk(c);
                        within(&grid.i, i) && within(&grid.j, j) && within(&grid.k, k)
                    })
                    .collect()
            }
        };
        if chosen.is_empty() {
            return Err(Error::field("scene", field, "selects no CV"));
        }
        Ok(chosen)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cv_selectors() {
        let dims = [4, 4, 4];
        assert_eq!(
            CvSelector::Name("top".into())
                .resolve("f", dims)
                .unwrap()
                .len(),
            16
        );
        assert_eq!(
            CvSelector::List(vec![1, 2]).resolve("f", dims).unwrap(),
            vec![1, 2]
        );
        let grid = CvSelector::Grid(GridSelector {
            i: Some(IndexRange::Span([1, 2])),
            j: Some(IndexRange::One(3)),
            k: None,
        });
        assert_eq!(grid.resolve("f", dims).unwrap().len(), 8);
        assert!(CvSelector::List(vec![64]).resolve("f", dims).is_err());
        assert!(
            CvSelector::Name("middle".into())
                .resolve("f", dims)
                .is_err()
        );
    }
}
