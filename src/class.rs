//! The four object classes, in the order every table and confusion matrix uses.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// A road-user class. The declaration order (van, car, motorcycle, pedestrian) is the row/column
/// order of every confusion matrix hybridcam prints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ObjectClass {
    Van,
    Car,
    Motorcycle,
    Pedestrian,
}

impl ObjectClass {
    /// All classes in table order.
    pub const ALL: [ObjectClass; 4] = [
        ObjectClass::Van,
        ObjectClass::Car,
        ObjectClass::Motorcycle,
        ObjectClass::Pedestrian,
    ];

    /// Index in table order (0..4).
    pub fn index(self) -> usize {
        self as usize
    }

    /// Class at a table index, if in range.
    pub fn from_index(i: usize) -> Option<Self> {
        Self::ALL.get(i).copied()
    }

    /// Lower-case name as used in files, the API and the CLI.
    pub fn name(self) -> &'static str {
        match self {
            ObjectClass::Van => "van",
            ObjectClass::Car => "car",
            ObjectClass::Motorcycle => "motorcycle",
            ObjectClass::Pedestrian => "pedestrian",
        }
    }

    /// True for the classes the car/van HOG+SVM handles.
    pub fn is_vehicle_body(self) -> bool {
        matches!(self, ObjectClass::Van | ObjectClass::Car)
    }
}

impl fmt::Display for ObjectClass {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The text was not one of the four class names.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown object class {0:?} (expected van, car, motorcycle or pedestrian)")]
pub struct UnknownClass(pub String);

impl FromStr for ObjectClass {
    type Err = UnknownClass;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "van" => Ok(ObjectClass::Van),
            "car" => Ok(ObjectClass::Car),
            "motorcycle" | "motorbike" => Ok(ObjectClass::Motorcycle),
            "pedestrian" | "person" => Ok(ObjectClass::Pedestrian),
            _ => Err(UnknownClass(s.to_string())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_order_is_table_order() {
        for (i, c) in ObjectClass::ALL.iter().enumerate() {
            assert_eq!(c.index(), i);
            assert_eq!(c.name().parse::<ObjectClass>().unwrap(), *c);
        }
        assert!("truck".parse::<ObjectClass>().is_err());
    }
}
