//! The scene vocabulary: semantic categories and acoustic materials.
//!
//! Both serialise as snake_case strings in scene files. The material names are the ten
//! materials of the benchmark's acoustic table (crona-acoustics owns their coefficients);
//! the default material of each category follows the paper's table "Representative acoustic
//! material configurations".

use serde::{Deserialize, Serialize};

/// Semantic category of a scene object.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Category {
    Chair,
    Table,
    Picture,
    Sink,
    Counter,
    Bed,
    ChestOfDrawers,
    Sofa,
    Cabinet,
    Plant,
    TvMonitor,
    Toilet,
    Bathtub,
    Shower,
    Mirror,
    Window,
    Cushion,
    Mat,
    Appliance,
}

/// The benchmark's sounding target categories, in the fixed order used by every multi-hot
/// category vector (state group, belief labels).
pub const TARGET_CATEGORIES: [Category; 7] = [
    Category::Chair,
    Category::Table,
    Category::Picture,
    Category::Sink,
    Category::Counter,
    Category::Bed,
    Category::ChestOfDrawers,
];

impl Category {
    /// Every category, in declaration order.
    pub const ALL: [Category; 19] = [
        Category::Chair,
        Category::Table,
        Category::Picture,
        Category::Sink,
        Category::Counter,
        Category::Bed,
        Category::ChestOfDrawers,
        Category::Sofa,
        Category::Cabinet,
        Category::Plant,
        Category::TvMonitor,
        Category::Toilet,
        Category::Bathtub,
        Category::Shower,
        Category::Mirror,
        Category::Window,
        Category::Cushion,
        Category::Mat,
        Category::Appliance,
    ];

    /// The snake_case name used in files and on the wire.
    pub fn name(self) -> &'static str {
        match self {
            Category::Chair => "chair",
            Category::Table => "table",
            Category::Picture => "picture",
            Category::Sink => "sink",
            Category::Counter => "counter",
            Category::Bed => "bed",
            Category::ChestOfDrawers => "chest_of_drawers",
            Category::Sofa => "sofa",
            Category::Cabinet => "cabinet",
            Category::Plant => "plant",
            Category::TvMonitor => "tv_monitor",
            Category::Toilet => "toilet",
            Category::Bathtub => "bathtub",
            Category::Shower => "shower",
            Category::Mirror => "mirror",
            Category::Window => "window",
            Category::Cushion => "cushion",
            Category::Mat => "mat",
            Category::Appliance => "appliance",
        }
    }

    /// Parses a snake_case category name.
    pub fn from_name(name: &str) -> Option<Category> {
        Category::ALL.into_iter().find(|c| c.name() == name)
    }

    /// Index in [`TARGET_CATEGORIES`], if this is a sounding target category.
    pub fn target_index(self) -> Option<usize> {
        TARGET_CATEGORIES.iter().position(|&c| c == self)
    }

    /// Acoustic material used when an object does not name one (paper's material table).
    pub fn default_material(self) -> Material {
        match self {
            Category::Chair | Category::Table | Category::Counter => Material::WoodThick,
            Category::Cabinet | Category::ChestOfDrawers => Material::WoodFloor,
            Category::Bed | Category::Sofa | Category::Cushion => Material::Curtain,
            Category::Sink | Category::Appliance => Material::Steel,
            Category::TvMonitor | Category::Mirror | Category::Window => Material::Glass,
            Category::Plant => Material::Foliage,
            Category::Mat => Material::Carpet,
            Category::Picture | Category::Toilet | Category::Bathtub | Category::Shower => {
                Material::Default
            }
        }
    }

    /// Display colour (sRGB) for renders and the flat-shaded `rgb` sensor.
    pub fn colour(self) -> [u8; 3] {
        match self {
            Category::Chair => [230, 159, 0],
            Category::Table => [213, 94, 0],
            Category::Picture => [204, 121, 167],
            Category::Sink => [86, 180, 233],
            Category::Counter => [0, 114, 178],
            Category::Bed => [0, 158, 115],
            Category::ChestOfDrawers => [240, 228, 66],
            Category::Sofa => [120, 170, 120],
            Category::Cabinet => [170, 140, 110],
            Category::Plant => [60, 140, 60],
            Category::TvMonitor => [70, 70, 90],
            Category::Toilet => [200, 200, 215],
            Category::Bathtub => [180, 205, 220],
            Category::Shower => [110, 150, 195],
            Category::Mirror => [196, 190, 228],
            Category::Window => [140, 218, 232],
            Category::Cushion => [200, 170, 200],
            Category::Mat => [226, 210, 186],
            Category::Appliance => [150, 150, 150],
        }
    }
}

impl std::fmt::Display for Category {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Acoustic material of a surface (names of the benchmark's acoustic material table).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Material {
    Default,
    AcousticTile,
    GypsumBoard,
    Carpet,
    Glass,
    Foliage,
    Steel,
    WoodThick,
    WoodFloor,
    Curtain,
}

impl Material {
    /// Every material, in declaration order.
    pub const ALL: [Material; 10] = [
        Material::Default,
        Material::AcousticTile,
        Material::GypsumBoard,
        Material::Carpet,
        Material::Glass,
        Material::Foliage,
        Material::Steel,
        Material::WoodThick,
        Material::WoodFloor,
        Material::Curtain,
    ];

    /// The snake_case name used in files (and by crona-acoustics' material table).
    pub fn name(self) -> &'static str {
        match self {
            Material::Default => "default",
            Material::AcousticTile => "acoustic_tile",
            Material::GypsumBoard => "gypsum_board",
            Material::Carpet => "carpet",
            Material::Glass => "glass",
            Material::Foliage => "foliage",
            Material::Steel => "steel",
            Material::WoodThick => "wood_thick",
            Material::WoodFloor => "wood_floor",
            Material::Curtain => "curtain",
        }
    }
}

/// Kind of a room: drives furniture in the generator and labels in renders.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RoomKind {
    Studio,
    Living,
    Dining,
    Kitchen,
    Bedroom,
    Bathroom,
    Hallway,
    Corridor,
    Office,
    Hall,
    Storage,
}

impl RoomKind {
    /// The snake_case name used in files.
    pub fn name(self) -> &'static str {
        match self {
            RoomKind::Studio => "studio",
            RoomKind::Living => "living",
            RoomKind::Dining => "dining",
            RoomKind::Kitchen => "kitchen",
            RoomKind::Bedroom => "bedroom",
            RoomKind::Bathroom => "bathroom",
            RoomKind::Hallway => "hallway",
            RoomKind::Corridor => "corridor",
            RoomKind::Office => "office",
            RoomKind::Hall => "hall",
            RoomKind::Storage => "storage",
        }
    }
}
