"""Command-line interface: parse, call the library, report.  No numerics here."""

import sys

import click
import numpy as np

from bemsweep import __version__
from bemsweep.errors import InputError


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="bemsweep")
def cli():
    """Boundary element sweeps of elastic particles in Stokes shear flow above a wall.

    Units: lengths in a (radius of the equal-volume sphere), times in 1/gammadot,
    stresses in mu*gammadot.
    """


@cli.command()
@click.option("--shape", type=click.Choice(["sphere", "prolate", "oblate"]), default="sphere", show_default=True)
@click.option("--aspect-ratio", type=float, default=1.0, show_default=True, help="minor/major axis, (0, 1]")
@click.option("--inclination", type=float, default=0.0, show_default=True, help="symmetry axis from +x toward +z, deg")
@click.option("--height", type=float, default=None, help="centroid height above the wall z = 0 (omit: no wall)")
@click.option("--level", type=int, default=2, show_default=True, help="icosphere refinement, 20*4**level elements")
@click.option("--elements", default="curved_linear", show_default=True, help="flat_constant | flat_linear | curved_linear")
def mobility(shape, aspect_ratio, inclination, height, level, elements):
    """Velocity and angular velocity of a free rigid particle in unit shear."""
    from bemsweep.fluid import RigidBodySolver
    from bemsweep.geometry import inclination_rotation, place, spheroid
    from bemsweep.operators import element_type

    curved, _ = element_type(elements)
    wall = height is not None
    mesh = place(spheroid(shape, aspect_ratio, level, curved), inclination_rotation(inclination), height or 0.0)
    m = RigidBodySolver(mesh, wall=wall, elements=elements).mobility(shear_rate=1.0)
    fmt = lambda v: "[" + ", ".join(f"{x: .6f}" for x in v) + "]"
    click.echo(f"elements          {mesh.n_elements} ({elements})")
    click.echo(f"wall              {'z = 0, centroid height %g' % height if wall else 'none'}")
    click.echo(f"velocity          {fmt(m.velocity)}  (gammadot a)")
    click.echo(f"angular_velocity  {fmt(m.angular_velocity)}  (gammadot)")
    click.echo(f"stresslet_xz      {m.stresslet[0, 2]: .6f}  (mu gammadot a^3)")
    click.echo(f"force residual    {np.linalg.norm(m.force):.2e}, torque residual {np.linalg.norm(m.torque):.2e}")


def main(argv=None):
    """Entry point: bad input is one line on stderr and exit status 2."""
    try:
        cli.main(args=argv, prog_name="bemsweep", standalone_mode=False)
    except InputError as exc:
        click.echo(f"bemsweep: error: {exc}", err=True)
        sys.exit(2)
    except click.exceptions.Abort:
        click.echo("bemsweep: aborted", err=True)
        sys.exit(130)
    except click.ClickException as exc:
        exc.show()
        sys.exit(2 if isinstance(exc, click.UsageError) else exc.exit_code)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)


if __name__ == "__main__":
    main()
