//! ROS 2 names (rcl's rules for node names, namespaces and topics), checked before anything is
//! opened: a name ROS would refuse would make keys no ROS 2 node ever matches.

use std::fmt;

/// A fully qualified ROS 2 name: a namespace (`/`, `/forklift_1`) or a topic (`/forklift_1/scan`).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Name(String);

/// Why a name is not a ROS 2 name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NameError {
    /// Empty.
    #[error("empty")]
    Empty,
    /// A character other than letters, digits, `_` and `/`.
    #[error("`{0}` is not allowed (letters, digits, `_` and `/` only)")]
    Char(char),
    /// A part starts with a digit.
    #[error("a part may not start with a digit (`{0}`)")]
    Digit(String),
    /// `//`, or a `/` at the end.
    #[error("an empty part (`//` or a trailing `/`)")]
    EmptyPart,
    /// A namespace must start with `/`.
    #[error("a namespace starts with `/`")]
    NotAbsolute,
    /// Longer than ROS allows.
    #[error("longer than {MAX_NAME} characters")]
    TooLong,
}

/// The longest name the bridge takes (rmw's topic length limit less room for the key's type).
pub const MAX_NAME: usize = 255;

fn check_parts(path: &str) -> Result<(), NameError> {
    if path.len() > MAX_NAME {
        return Err(NameError::TooLong);
    }
    for part in path.split('/') {
        if part.is_empty() {
            return Err(NameError::EmptyPart);
        }
        if let Some(c) = part
            .chars()
            .find(|c| !(c.is_ascii_alphanumeric() || *c == '_'))
        {
            return Err(NameError::Char(c));
        }
        if part.starts_with(|c: char| c.is_ascii_digit()) {
            return Err(NameError::Digit(part.to_string()));
        }
    }
    Ok(())
}

/// A node name: one part.
pub fn check_node_name(name: &str) -> Result<(), NameError> {
    if name.is_empty() {
        return Err(NameError::Empty);
    }
    if name.contains('/') {
        return Err(NameError::Char('/'));
    }
    check_parts(name)
}

/// A robot id as a namespace: every character a ROS name cannot hold becomes `_`, a leading digit
/// gets a `_` before it (`forklift-1` → `/forklift_1`, `7` → `/_7`).
pub fn from_robot_id(robot: &str) -> String {
    let mut s: String = robot
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    if s.starts_with(|c: char| c.is_ascii_digit()) {
        s.insert(0, '_');
    }
    format!("/{s}")
}

impl Name {
    /// A namespace: `/` or `/a/b`.
    pub fn namespace(ns: &str) -> Result<Self, NameError> {
        if ns.is_empty() {
            return Err(NameError::Empty);
        }
        let rest = ns.strip_prefix('/').ok_or(NameError::NotAbsolute)?;
        if !rest.is_empty() {
            check_parts(rest)?;
        }
        Ok(Self(ns.to_string()))
    }

    /// A topic, absolute (`/tf`) or relative to `namespace` (`scan` in `/forklift_1`:
    /// `/forklift_1/scan`).
    pub fn topic(name: &str, namespace: &Name) -> Result<Self, NameError> {
        if name.is_empty() {
            return Err(NameError::Empty);
        }
        let full = match name.strip_prefix('/') {
            Some(_) => name.to_string(),
            None if namespace.0 == "/" => format!("/{name}"),
            None => format!("{}/{name}", namespace.0),
        };
        check_parts(&full[1..])?;
        Ok(Self(full))
    }

    /// The name, with its leading `/`.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// Whether this is the root namespace `/`.
    pub fn is_root(&self) -> bool {
        self.0 == "/"
    }
}

impl fmt::Display for Name {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_resolve_as_rcl_resolves_them() {
        let ns = Name::namespace("/forklift_1").unwrap();
        assert_eq!(
            Name::topic("scan", &ns).unwrap().as_str(),
            "/forklift_1/scan"
        );
        assert_eq!(Name::topic("/tf", &ns).unwrap().as_str(), "/tf");
        let root = Name::namespace("/").unwrap();
        assert_eq!(Name::topic("scan", &root).unwrap().as_str(), "/scan");
        assert_eq!(from_robot_id("forklift-1"), "/forklift_1");
        assert_eq!(from_robot_id("7"), "/_7");
    }

    #[test]
    fn names_ros_would_refuse_are_refused() {
        let ns = Name::namespace("/a").unwrap();
        assert_eq!(Name::topic("sc-an", &ns), Err(NameError::Char('-')));
        assert_eq!(Name::topic("a//b", &ns), Err(NameError::EmptyPart));
        assert_eq!(Name::topic("scan/", &ns), Err(NameError::EmptyPart));
        assert_eq!(Name::topic("2d", &ns), Err(NameError::Digit("2d".into())));
        assert_eq!(Name::namespace("a"), Err(NameError::NotAbsolute));
        assert_eq!(check_node_name("for/kflow"), Err(NameError::Char('/')));
        assert_eq!(check_node_name(""), Err(NameError::Empty));
        assert!(Name::topic(&"a".repeat(300), &ns).is_err());
    }
}
