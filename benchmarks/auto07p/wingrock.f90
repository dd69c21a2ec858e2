!----------------------------------------------------------------------
! AUTO-07p equation file for the wing-rock models of
! Ananthkrishnan & Sudhakar (J. Guidance 1996), written from
! docs/model.md (Table 1 read literally: factors 2 and 0.5*b kept).
!
! The model is chosen by NDIM in the constants file:
!   NDIM = 4 : basic lateral model, U = (beta, phi, p, r)
!   NDIM = 6 : augmented model,     U = (beta, phi, p, r, tau1, tau2)
!
! Parameters
!   PAR(1) = alpha  [rad]
!   PAR(2) = omega  (oscillator frequency, augmented model)
!   PAR(3) = delta  (oscillator damping)
!   PAR(4) = eps    (coupling)
!   PAR(11)= period (AUTO's convention for IPS=2)
!   PAR(21)= alpha in degrees (output only, set in PVLS)
!----------------------------------------------------------------------

SUBROUTINE FUNC(NDIM,U,ICP,PAR,IJAC,F,DFDU,DFDP)
  IMPLICIT NONE
  INTEGER, INTENT(IN) :: NDIM, ICP(*), IJAC
  DOUBLE PRECISION, INTENT(IN) :: U(NDIM), PAR(*)
  DOUBLE PRECISION, INTENT(OUT) :: F(NDIM)
  DOUBLE PRECISION, INTENT(INOUT) :: DFDU(NDIM,NDIM), DFDP(NDIM,*)

  DOUBLE PRECISION, PARAMETER :: XM=2154.d0, B=6.10d0, S=40.18d0, V=71.25d0
  DOUBLE PRECISION, PARAMETER :: RHO=1.2256d0, G=9.81d0
  DOUBLE PRECISION, PARAMETER :: XIX=2182.d0, XIZ=25430.d0, XIXZ=1615.d0
  DOUBLE PRECISION, PARAMETER :: Y1=-0.382d0, YR=0.d0
  DOUBLE PRECISION, PARAMETER :: Y3=-1.958d0, XL3=0.d0, XN3=2.492d0
  DOUBLE PRECISION AL, K1, K2, Q, I1, I2, E, K3, K4
  DOUBLE PRECISION YP, XL1, XLP, XLR, XN1, XNP, XNR
  DOUBLE PRECISION BETA, PHI, P, R, B3, F1, TAU1, TAU2, OM, DEL, EPS

  AL = PAR(1)
  K1 = RHO*S*V/XM
  K2 = K1*B/(2.d0*V)
  Q  = 0.5d0*RHO*V*V
  I1 = XIXZ/XIX
  I2 = XIXZ/XIZ
  E  = 1.d0 - I1*I2
  K3 = Q*S*B/E
  K4 = K3*B/(2.d0*V)

  YP  = 0.014d0 + 0.505d0*AL - 0.47d0*AL*AL
  XL1 = 0.0371d0 - 0.7367d0*AL
  XLP = -0.132d0 + 0.08d0*AL
  XLR = 0.006d0 + 0.54d0*AL
  XN1 = 0.0657d0 + 0.3274d0*AL
  XNP = 0.0125d0*AL - 0.938d0*AL*AL
  XNR = -0.351d0 - 0.089d0*AL

  BETA = U(1)
  PHI  = U(2)
  P    = U(3)
  R    = U(4)
  B3   = BETA**3

  F1 = 2.d0*K1*Y1*BETA + (G/V)*COS(AL)*PHI + 2.d0*K2*YP*P &
       + (-1.d0 + 2.d0*K2*YR)*R + 0.5d0*B*K1*Y3*B3
  F(2) = P
  F(3) = (K3/XIX)*(XL1 + I2*XN1)*BETA + (K4/XIX)*(XLP + I2*XNP)*P &
       + (K4/XIX)*(XLR + I2*XNR)*R + (K3/XIX)*(XL3 + I2*XN3)*B3
  F(4) = (K3/XIZ)*(XN1 + I1*XL1)*BETA + (K4/XIZ)*(XNP + I1*XLP)*P &
       + (K4/XIZ)*(XNR + I1*XLR)*R + (K3/XIZ)*(XN3 + I1*XL3)*B3

  IF (NDIM == 6) THEN
     OM   = PAR(2)
     DEL  = PAR(3)
     EPS  = PAR(4)
     TAU1 = U(5)
     TAU2 = U(6)
     F(1) = F1 + TAU1*P
     F(5) = TAU2
     F(6) = -DEL*TAU2 - OM*OM*TAU1 - EPS*BETA*P
  ELSE
     F(1) = F1
  ENDIF

END SUBROUTINE FUNC

SUBROUTINE STPNT(NDIM,U,PAR,T)
  IMPLICIT NONE
  INTEGER, INTENT(IN) :: NDIM
  DOUBLE PRECISION, INTENT(INOUT) :: U(NDIM),PAR(*)
  DOUBLE PRECISION, INTENT(IN) :: T

  ! Start on the trivial equilibrium at alpha = 12 deg (well below the
  ! Hopf point near 13.46 deg); omega, delta, eps are overridden by
  ! PAR entries in the constants file when given there.
  PAR(1) = 12.d0*ATAN(1.d0)*4.d0/180.d0
  PAR(2) = 4.8d0
  PAR(3) = 0.2d0
  PAR(4) = 1.0d0
  U(1:NDIM) = 0.d0

END SUBROUTINE STPNT

SUBROUTINE PVLS(NDIM,U,PAR)
  IMPLICIT NONE
  INTEGER, INTENT(IN) :: NDIM
  DOUBLE PRECISION, INTENT(IN) :: U(NDIM)
  DOUBLE PRECISION, INTENT(INOUT) :: PAR(*)

  ! alpha in degrees, printed as an overspecified parameter.  Peak values
  ! are taken by the Python driver from the MAX/MIN columns of fort.7 and,
  ! at special points, from the collocation polynomials stored in fort.8.
  PAR(21) = PAR(1)*45.d0/ATAN(1.d0)

END SUBROUTINE PVLS

SUBROUTINE BCND
END SUBROUTINE BCND

SUBROUTINE ICND
END SUBROUTINE ICND

SUBROUTINE FOPT
END SUBROUTINE FOPT
