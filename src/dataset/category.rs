//! The six object categories of the NOCS benchmarks, with the class ids, names and ShapeNet
//! synsets the data sets use (docs/architecture.md §3: 0 BG, 1 bottle, 2 bowl, 3 camera, 4 can, 5 laptop, 6 mug).

/// An object category. The discriminant is the NOCS class id; 0 (background / distractor) is
/// not a category and has no variant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Category {
    Bottle = 1,
    Bowl = 2,
    Camera = 3,
    Can = 4,
    Laptop = 5,
    Mug = 6,
}

impl Category {
    /// All categories in class-id order.
    pub const ALL: [Category; 6] =
        [Category::Bottle, Category::Bowl, Category::Camera, Category::Can, Category::Laptop, Category::Mug];

    /// The NOCS class id (1..=6).
    pub const fn class_id(self) -> u8 {
        self as u8
    }

    /// The category of a NOCS class id; `None` for 0 (distractor) and unknown ids.
    pub const fn from_class_id(id: u8) -> Option<Self> {
        match id {
            1 => Some(Self::Bottle),
            2 => Some(Self::Bowl),
            3 => Some(Self::Camera),
            4 => Some(Self::Can),
            5 => Some(Self::Laptop),
            6 => Some(Self::Mug),
            _ => None,
        }
    }

    /// Lower-case name as the NOCS code spells it.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Bottle => "bottle",
            Self::Bowl => "bowl",
            Self::Camera => "camera",
            Self::Can => "can",
            Self::Laptop => "laptop",
            Self::Mug => "mug",
        }
    }

    /// The ShapeNetCore synset id CAMERA25's `_meta.txt` files carry for the category.
    pub const fn synset(self) -> &'static str {
        match self {
            Self::Bottle => "02876657",
            Self::Bowl => "02880940",
            Self::Camera => "02942699",
            Self::Can => "02946921",
            Self::Laptop => "03642806",
            Self::Mug => "03797390",
        }
    }

    /// Whether the benchmark treats the category as symmetric about its y axis (a mug only
    /// when its handle is hidden, which is a per-instance fact, so `false` here).
    pub const fn is_symmetric(self) -> bool {
        matches!(self, Self::Bottle | Self::Bowl | Self::Can)
    }
}

impl std::fmt::Display for Category {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn class_ids_round_trip_and_zero_is_not_a_category() {
        for (i, c) in Category::ALL.iter().enumerate() {
            assert_eq!(c.class_id() as usize, i + 1);
            assert_eq!(Category::from_class_id(c.class_id()), Some(*c));
        }
        assert_eq!(Category::from_class_id(0), None);
        assert_eq!(Category::from_class_id(7), None);
        assert_eq!(serde_json::to_string(&Category::Mug).unwrap(), "\"mug\"");
    }
}
