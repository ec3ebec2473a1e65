//! Time-stepped soft spheres with a linear spring-dashpot contact.
