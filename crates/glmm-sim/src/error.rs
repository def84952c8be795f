//! The crate's error type.

use std::path::PathBuf;

/// Everything that can go wrong in `glmm-sim`.
#[non_exhaustive]
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A URDF file could not be read from disk.
    #[error("cannot read URDF file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The URDF text is not well-formed XML or does not follow the URDF schema.
    #[error("malformed URDF ({origin}): {message}")]
    MalformedUrdf {
        /// The file name, or `<string>` for inline text.
        origin: String,
        /// The parser's message.
        message: String,
    },
    /// A joint refers to a link that the URDF does not declare.
    #[error("joint `{joint}` refers to missing {role} link `{link}`")]
    MissingLink {
        /// The joint element's name.
        joint: String,
        /// `parent` or `child`.
        role: &'static str,
        /// The missing link's name.
        link: String,
    },
    /// A link named by the caller (e.g. the chain's tip) does not exist.
    #[error("link `{link}` not found in the URDF")]
    LinkNotFound {
        /// The link's name.
        link: String,
    },
    /// A joint type this crate cannot simulate (floating, planar, spherical).
    #[error("joint `{joint}` has unsupported type `{joint_type}`")]
    UnsupportedJoint {
        /// The joint element's name.
        joint: String,
        /// The joint's type.
        joint_type: String,
    },
    /// The URDF's joints do not form a tree (a link with two parents, or no root).
    #[error("URDF is not a tree: {reason}")]
    NotATree {
        /// What is wrong.
        reason: String,
    },
    /// The chain from the root to the tip has the wrong number of moving joints.
    #[error("kinematic chain `{root}` -> `{tip}` has {found} moving joints, expected {expected}")]
    WrongDof {
        /// Root link.
        root: String,
        /// Tip link.
        tip: String,
        /// Expected number of moving joints.
        expected: usize,
        /// Number found.
        found: usize,
    },
    /// A mesh referenced by a link cannot be found on disk.
    #[error("link `{link}`: mesh `{filename}` not found (looked at {resolved})")]
    MissingMesh {
        /// The link.
        link: String,
        /// The filename as written in the URDF.
        filename: String,
        /// The path it was resolved to.
        resolved: PathBuf,
    },
    /// A `package://` URI names a package the caller did not map.
    #[error("link `{link}`: mesh `{filename}` uses package `{package}`, which is not mapped")]
    UnmappedPackage {
        /// The link.
        link: String,
        /// The filename as written in the URDF.
        filename: String,
        /// The package name.
        package: String,
    },
    /// A mesh file exists but cannot be read or parsed (I/O error, malformed STL/OBJ/COLLADA).
    #[error("link `{link}`: cannot read mesh {path}: {reason}")]
    MeshUnreadable {
        /// The link whose `<collision>` names the mesh.
        link: String,
        /// The file.
        path: PathBuf,
        /// The reader's message.
        reason: String,
    },
    /// A mesh was read but gives no collider (no triangles, non-finite vertices, a flat or
    /// degenerate shape whose convex hull does not exist).
    #[error("link `{link}`: mesh {path} gives no collider: {reason}")]
    MeshCollider {
        /// The link whose `<collision>` names the mesh.
        link: String,
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// A link or joint named in a [`crate::RobotConfig`] is not in the URDF.
    #[error("robot.{field}: {kind} `{name}` not found in {urdf}")]
    RobotPartNotFound {
        /// The config field that names it (`base_link`, `finger_joints`, …).
        field: &'static str,
        /// `link` or `joint`.
        kind: &'static str,
        /// The name that was asked for.
        name: String,
        /// The URDF (file path, or `<bundled panda.urdf>`).
        urdf: String,
    },
    /// A link or joint named in a [`crate::RobotConfig`] exists but does not fit the role the
    /// task needs (a finger joint that is not prismatic, a base that is not an ancestor of the
    /// TCP, …).
    #[error("robot.{field}: expected {expected}, found {found}")]
    RobotStructure {
        /// The config field.
        field: &'static str,
        /// What the task needs.
        expected: String,
        /// What the URDF has.
        found: String,
    },
    /// A number in a URDF element is not finite or out of its range.
    #[error("URDF element `{element}`: invalid {field} = {value}")]
    InvalidUrdfValue {
        /// The element (link or joint name).
        element: String,
        /// The field.
        field: &'static str,
        /// The value.
        value: f64,
    },
    /// An action (or another input vector) has the wrong length.
    #[error("{what}: expected length {expected}, got {found}")]
    WrongLength {
        /// What was passed.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Length found.
        found: usize,
    },
    /// An input contains NaN or infinity.
    #[error("{what}[{index}] is not finite ({value})")]
    NonFinite {
        /// What was passed.
        what: &'static str,
        /// Index of the bad entry.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A batch with autoreset disabled was stepped with an environment whose episode ended and
    /// that was not reset since.
    #[error(
        "environment {index}'s episode has ended and the batch's autoreset is disabled: reset it \
         (with a reset mask) before stepping it"
    )]
    EpisodeEnded {
        /// The first such environment.
        index: usize,
    },
    /// A configuration field is out of range.
    #[error("invalid config field `{field}`: {reason}")]
    InvalidConfig {
        /// The field.
        field: &'static str,
        /// Why it is invalid.
        reason: String,
    },
    /// A number of cubes outside the supported range.
    #[error("`{field}`: {found} cubes, the scene holds {min} ..= {max}")]
    CubeCount {
        /// The field (e.g. `layout.n_cubes`).
        field: &'static str,
        /// Fewest cubes supported.
        min: usize,
        /// Most cubes supported.
        max: usize,
        /// The count asked for.
        found: usize,
    },
    /// A cube layout whose cubes cannot be placed at the minimum spacing, or on the table,
    /// with the placement noise at its worst.
    #[error("`{field}`: {n_cubes} cubes do not fit: {what} is {available_m} m, needs {needed_m} m")]
    PlacementDoesNotFit {
        /// The field that would have to change (`layout.min_spacing`, `table_size`, …).
        field: &'static str,
        /// The number of cubes.
        n_cubes: usize,
        /// Which distance (e.g. "the closest pair of cube centres, noise included").
        what: &'static str,
        /// The distance needed (m).
        needed_m: f64,
        /// The distance the layout gives (m).
        available_m: f64,
    },
    /// A saved environment state does not fit this environment.
    #[error("invalid environment state: {reason}")]
    InvalidState {
        /// Why.
        reason: String,
    },
    /// A joint trajectory is malformed (empty, unsorted times, lengths differ).
    #[error("invalid trajectory: {reason}")]
    InvalidTrajectory {
        /// Why.
        reason: String,
    },
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
