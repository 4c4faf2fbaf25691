"""WGS84 geodetic <-> ECEF <-> local ENU, vectorized.

JSBSim positions every aircraft on the WGS84 ellipsoid; a fleet shares one
local East-North-Up frame about a geodetic origin. The ellipsoid constants
are JSBSim's own (FGInertial), so the frames agree to rounding.
"""

import numpy as np

FT_M = 0.3048
A_M = 20925646.32546 * FT_M  # JSBSim's WGS84 semi-major axis
B_M = 20855486.5951 * FT_M  # and semi-minor axis
E2 = 1.0 - (B_M / A_M) ** 2


def geodetic_to_ecef(lat_rad, lon_rad, h_m):
    lat, lon, h = np.asarray(lat_rad), np.asarray(lon_rad), np.asarray(h_m)
    n = A_M / np.sqrt(1.0 - E2 * np.sin(lat) ** 2)
    return np.stack(
        (
            (n + h) * np.cos(lat) * np.cos(lon),
            (n + h) * np.cos(lat) * np.sin(lon),
            (n * (1.0 - E2) + h) * np.sin(lat),
        ),
        axis=-1,
    )


def ecef_to_geodetic(ecef_m):
    """Closed start plus fixed-point iterations on latitude (converges to < 1e-9 m in 5)."""
    x, y, z = np.moveaxis(np.asarray(ecef_m, dtype=float), -1, 0)
    lon = np.arctan2(y, x)
    p = np.hypot(x, y)
    lat = np.arctan2(z, p * (1.0 - E2))
    for _ in range(5):
        n = A_M / np.sqrt(1.0 - E2 * np.sin(lat) ** 2)
        h = p / np.cos(lat) - n
        lat = np.arctan2(z, p * (1.0 - E2 * n / (n + h)))
    n = A_M / np.sqrt(1.0 - E2 * np.sin(lat) ** 2)
    h = p / np.cos(lat) - n
    return lat, lon, h


class LocalFrame:
    """ENU frame about a geodetic origin (latitude, longitude in degrees, height in m)."""

    def __init__(self, lat_deg: float, lon_deg: float, h_m: float = 0.0):
        lat, lon = np.radians(lat_deg), np.radians(lon_deg)
        self.origin_ecef_m = geodetic_to_ecef(lat, lon, h_m)
        sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
        # rows: east, north, up unit vectors in ECEF
        self.rotation = np.array([[-so, co, 0.0], [-sl * co, -sl * so, cl], [cl * co, cl * so, sl]])

    def ecef_to_enu(self, ecef_m):
        return (np.asarray(ecef_m) - self.origin_ecef_m) @ self.rotation.T

    def enu_to_ecef(self, enu_m):
        return np.asarray(enu_m) @ self.rotation + self.origin_ecef_m

    def enu_to_geodetic(self, enu_m):
        """Latitude and longitude in degrees, height above the ellipsoid in m."""
        lat, lon, h = ecef_to_geodetic(self.enu_to_ecef(enu_m))
        return np.degrees(lat), np.degrees(lon), h


def north_convergence_rad(frame: LocalFrame, lat_rad, lon_rad):
    """Angle from the frame's north to the local (true) north at a point, clockwise.

    Local true headings convert to frame headings by adding it; zero at the
    origin, about 0.14 deg 15 km east of an origin at 47 deg N.
    """
    lat, lon = np.asarray(lat_rad), np.asarray(lon_rad)
    north_ecef = np.stack((-np.sin(lat) * np.cos(lon), -np.sin(lat) * np.sin(lon), np.cos(lat)), axis=-1)
    north_enu = north_ecef @ frame.rotation.T
    return np.arctan2(north_enu[..., 0], north_enu[..., 1])


def geodetic_above(frame: LocalFrame, east_m, north_m, height_m, iterations: int = 4):
    """Latitude/longitude (deg) of the point at ``height_m`` above the ellipsoid whose
    frame coordinates are (east, north, *): the height is along the local normal,
    not the frame's up, so iterate on the frame's up coordinate."""
    east, north, height = (np.asarray(a, dtype=float) for a in (east_m, north_m, height_m))
    up = height.copy()
    for _ in range(iterations):
        lat, lon, h = frame.enu_to_geodetic(np.stack((east, north, up), axis=-1))
        up = up + (height - h)
    return frame.enu_to_geodetic(np.stack((east, north, up), axis=-1))
